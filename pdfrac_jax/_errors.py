"""Error types raised by pdfrac_jax."""


class SceneError(ValueError):
    """Invalid user input: names the field, the value, and how to fix it."""


class SimulationError(RuntimeError):
    """A run-time failure of a simulation (non-finite state, energy blow-up)."""


class RunInterrupted(SimulationError):
    """A run stopped by SIGINT or SIGTERM at a chunk boundary; its run file (if any) is
    closed, marked incomplete and holds a restart point at `step`."""

    def __init__(self, message: str, *, step: int, time: float, signal_name: str):
        super().__init__(message)
        self.step = step
        self.time = time
        self.signal_name = signal_name


class RunFileError(OSError):
    """A run file that cannot be written, replaced, read or resumed: names the path,
    the reason and the fix."""
