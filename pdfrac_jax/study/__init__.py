"""Studies of the solver itself: what accuracy costs (`pdfrac study accuracy`)."""

from ._accuracy import QUICK_REFERENCE as QUICK_REFERENCE
from ._accuracy import REFERENCE as REFERENCE
from ._accuracy import VARIANTS as VARIANTS
from ._accuracy import Variant as Variant
from ._accuracy import accuracy_study as accuracy_study
from ._accuracy import convergence_orders as convergence_orders
from ._plot import plot_accuracy as plot_accuracy
from ._plot import read_rows as read_rows
from ._waves import wave_errors as wave_errors
