"""Static solutions: equilibrium at a load time (`equilibrium`, Newton-Krylov with an
implicit gradient) and quasi-static loading in load steps (`quasi_static`)."""

from ._equilibrium import Equilibrium as Equilibrium
from ._equilibrium import check_static as check_static
from ._equilibrium import equilibrium as equilibrium
from ._quasi_static import QuasiStatic as QuasiStatic
from ._quasi_static import quasi_static as quasi_static
