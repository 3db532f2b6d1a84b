"""Runs over several devices: sweep members split over a mesh, or one grid split along x."""

from ._grid import advance_sharded as advance_sharded
from ._grid import check_grid_split as check_grid_split
from ._grid import grid_mesh as grid_mesh
from ._grid import place_on_grid as place_on_grid
from ._mesh import device_list as device_list
from ._mesh import make_mesh as make_mesh
