"""The XDMF sidecar `<run>.xdmf`: every written frame on a uniform grid, for ParaView.

The plate is a one-node-thick 3D co-rectilinear mesh (XDMF orders axes z, y, x), so
readers place it in the x-y plane; each attribute names a per-frame view
/frames/<field>/<k> (an HDF5 virtual dataset, no copy): ParaView's XDMF (xdmf2) and
Xdmf3 readers both read those without hyperslabs, whose handling differs between them.
"""

import os
from xml.sax.saxutils import escape

import numpy as np

from .._fields import FIELDS


def write_xdmf(file, path: str, lattice) -> None:
    """Write the sidecar of the open run file `file` (at `path`) for its written frames."""
    nx, ny = lattice.shape
    h = float(lattice.spacing)
    x0, y0 = (o + 0.5 * h for o in lattice.origin)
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
            f'<DataItem Dimensions="1 {ny} {nx}" NumberType="UChar" Precision="1" '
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
            dims = f"1 {ny} {nx}" + (f" {ds.shape[-1]}" if vector else "")
            attrs.append(
                f'<Attribute Name="{field}" AttributeType="{"Vector" if vector else "Scalar"}"'
                f' Center="Node"><DataItem Dimensions="{dims}" NumberType="Float" '
                f'Precision="{ds.dtype.itemsize}" Format="HDF">{name}:/frames/{field}/{k}'
                "</DataItem></Attribute>"
            )
        grids.append(
            f'<Grid Name="t{t:.9g}" GridType="Uniform"><Time Value="{t:.9g}"/>'
            f'<Topology TopologyType="3DCoRectMesh" Dimensions="1 {ny} {nx}"/>'
            '<Geometry GeometryType="ORIGIN_DXDYDZ">'
            f'<DataItem Dimensions="3" Format="XML">0 {y0:.9g} {x0:.9g}</DataItem>'
            f'<DataItem Dimensions="3" Format="XML">1 {h:.9g} {h:.9g}</DataItem>'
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
