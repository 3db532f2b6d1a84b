"""The XDMF sidecar `<run>.xdmf`: every written frame on a uniform grid, for ParaView.

A 3D body is a 3D co-rectilinear mesh (XDMF orders axes z, y, x, as the run file stores
them); a plate is a one-node-thick one, so that readers place it in the x-y plane. Each
attribute names a per-frame view
/frames/<field>/<k> (an HDF5 virtual dataset, no copy): ParaView's XDMF (xdmf2) and
Xdmf3 readers both read those without hyperslabs, whose handling differs between them.
"""

import os
from xml.sax.saxutils import escape

import numpy as np

from .._fields import FIELDS


def write_xdmf(file, path: str, lattice) -> None:
    """Write the sidecar of the open run file `file` (at `path`) for its written frames."""
    h = float(lattice.spacing)
    first = [o + 0.5 * h for o in lattice.origin]  # the first node's coordinates
    if lattice.dim == 2:
        grid = "1 {} {}".format(*lattice.shape[::-1])
        origin = f"0 {first[1]:.9g} {first[0]:.9g}"
        steps = f"1 {h:.9g} {h:.9g}"
    else:
        grid = "{} {} {}".format(*lattice.shape[::-1])
        origin = " ".join(f"{x:.9g}" for x in first[::-1])
        steps = f"{h:.9g} {h:.9g} {h:.9g}"
    name = escape(os.path.basename(path))
    times = file["time"][:]
    field_rows = {
        field: group["time"][: group["values"].shape[0]] for field, group in file["fields"].items()
    }
    # Static node masks, in every frame's grid (ParaView shows them beside the fields).
    static = []
    if "grid/no_fail" in file:
        static.append(
            '<Attribute Name="no_fail" AttributeType="Scalar" Center="Node">'
            f'<DataItem Dimensions="{grid}" NumberType="UChar" Precision="1" '
            f'Format="HDF">{name}:/grid/no_fail</DataItem></Attribute>'
        )
    grids = []
    for t in times:
        attrs = list(static)
        for field, field_times in field_rows.items():
            hits = np.flatnonzero(field_times == t)
            if not hits.size:
                continue
            k = int(hits[0])
            ds = file["fields"][field]["values"]
            vector = FIELDS[field].vector
            dims = grid + (f" {ds.shape[-1]}" if vector else "")
            attrs.append(
                f'<Attribute Name="{field}" AttributeType="{"Vector" if vector else "Scalar"}"'
                f' Center="Node"><DataItem Dimensions="{dims}" NumberType="Float" '
                f'Precision="{ds.dtype.itemsize}" Format="HDF">{name}:/frames/{field}/{k}'
                "</DataItem></Attribute>"
            )
        grids.append(
            f'<Grid Name="t{t:.9g}" GridType="Uniform"><Time Value="{t:.9g}"/>'
            f'<Topology TopologyType="3DCoRectMesh" Dimensions="{grid}"/>'
            '<Geometry GeometryType="ORIGIN_DXDYDZ">'
            f'<DataItem Dimensions="3" Format="XML">{origin}</DataItem>'
            f'<DataItem Dimensions="3" Format="XML">{steps}</DataItem>'
            "</Geometry>" + "".join(attrs) + "</Grid>"
        )
    text = (
        '<?xml version="1.0" ?>\n<Xdmf Version="3.0"><Domain>'
        '<Grid Name="frames" GridType="Collection" CollectionType="Temporal">\n'
        + "\n".join(grids)
        + "\n</Grid></Domain></Xdmf>\n"
    )
    sidecar = os.path.splitext(path)[0] + ".xdmf"
    partial = sidecar + ".partial"
    with open(partial, "w") as fh:
        fh.write(text)
    os.replace(partial, sidecar)  # a reader never sees half a sidecar
