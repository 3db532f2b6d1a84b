"""The run file: HDF5 (h5py) with units attributes, the scene as TOML text, an XDMF sidecar.

The writer and the reader side by side, both driven by the field registry (`_fields`).

Layout (2D arrays are stored row = y, column = x, so that ParaView and image tools show
the plate the right way up; vectors carry their components last):
  /                       attrs: title, package, version, units, completed, status
  /scene                  TOML text of the scene
  /grid/x, /grid/y        node coordinates (m); /grid/material (node mask); /grid/no_fail
                          (nodes of no-fail regions, when the scene has them)
  /parameters/*           dt, dt_limit, C_plus, critical_r, ... (scalars with units)
  /time                   [n_frames] (s)
  /fields/<name>/values   [n_saved, ny, nx(, 2)] with attrs units (damage gzip-compressed)
  /fields/<name>/time     [n_saved] (s): each field has its own save schedule
  /energies/<name>        [n_frames] (J/m: per unit thickness in 2D)
  /reactions/force        [n_frames, n_motions, 2] (N/m): what each prescribed motion
                          exerts on the body; attrs names, kinds, components
  /reactions/displacement [n_frames, n_motions, 2] (m): the mean displacement of its nodes
  /frames/<name>/<k>      [1, ny, nx(, 2)]: frame k of the field, a virtual dataset (a view
                          of /fields/<name>/values[k], no copy) that the XDMF sidecar names
  /restart/               the full state at the last restart points (see `_restart`)

Crash safety: the file is flushed after every frame, so a killed run keeps every frame
written before the kill and the file stays readable (the format is the oldest HDF5 one,
which keeps no "open for writing" flag that a kill would leave set; see `_layout`); it is
created under a temporary name and renamed into place once its layout and first restart
point exist. `completed` (root attribute) is true only for a run that reached its end.
"""

from ._layout import check_output as check_output
from ._reader import RunData as RunData
from ._reader import read_run as read_run
from ._reader import read_scene_toml as read_scene_toml
from ._writer import H5Writer as H5Writer
from ._writer import condition_layout as condition_layout
