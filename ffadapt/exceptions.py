"""Exceptions raised by ffadapt.

Every error the package raises on bad input derives from :class:`FFAdaptError`, so a caller
(and the CLI, which turns them into a one-line message and exit code 2) can catch them all.
"""

from __future__ import annotations


class FFAdaptError(Exception):
    """Base class of all ffadapt errors.

    The message is one line: any line breaks in it (e.g. from the repr of an array the caller
    passed) are folded into spaces.
    """

    def __init__(self, *args: object) -> None:
        """Fold the line breaks of a string message (the first argument) into spaces."""
        if args and isinstance(args[0], str) and ("\n" in args[0] or "\r" in args[0]):
            args = (" ".join(args[0].split()), *args[1:])
        super().__init__(*args)


class URDFError(FFAdaptError):
    """A URDF file cannot be used: missing, malformed, or physically invalid.

    Attributes:
        path: the file (or ``"<string>"``) the problem was found in.
        problem: what is wrong, in one line.
    """

    def __init__(self, path: object, problem: str) -> None:
        """Keep ``path`` (as a string) and ``problem``; the message is ``"PATH: PROBLEM"``."""
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class ModelError(FFAdaptError):
    """A model cannot be built or used as asked (e.g. no serial path to the end-effector)."""


class StateError(FFAdaptError, ValueError):
    """A state, reference or parameter vector has a wrong shape or a non-finite entry.

    Attributes:
        name: the argument that is wrong.
    """

    def __init__(self, name: str, problem: str) -> None:
        """Keep ``name``; the message is ``"NAME: PROBLEM"``."""
        self.name = name
        super().__init__(f"{name}: {problem}")


class GainError(FFAdaptError, ValueError):
    """A controller gain has a wrong shape, is not symmetric or not positive definite.

    Attributes:
        name: the gain that is wrong (e.g. ``"K_v"``).
    """

    def __init__(self, name: str, problem: str) -> None:
        """Keep ``name``; the message is ``"gain NAME: PROBLEM"``."""
        self.name = name
        super().__init__(f"gain {name}: {problem}")


class SingularityError(FFAdaptError):
    """The coupling inertia H_em is (numerically) rank deficient and no damping is set."""


class ConfigError(FFAdaptError, ValueError):
    """A scenario, sweep or CLI configuration value is invalid."""


class OutputError(ConfigError):
    """An output cannot be written where it was asked for.

    The disk is full, a file-size limit or the permissions forbid it, or the name holds
    something ffadapt never replaces (a directory, a device, a FIFO, a socket).

    Attributes:
        path: the file or directory (as a string).
        problem: what is wrong, without the path (e.g. ``"cannot write: No space left on
            device"``).
    """

    def __init__(self, path: object, message: str, problem: str = "") -> None:
        """Keep ``path`` (as a string) and ``problem`` beside the one-line ``message``."""
        self.path = str(path)
        self.problem = problem or message
        super().__init__(message)


class SimulationDiverged(FFAdaptError):
    """A simulation produced a non-finite state or left the joint limits.

    Attributes:
        t: simulated time at which the run stopped [s].
        result: what was simulated until then (may be ``None``).
    """

    def __init__(self, message: str, t: float, result: object = None) -> None:
        """Keep ``t`` and ``result`` beside the one-line ``message``."""
        self.t = t
        self.result = result
        super().__init__(message)


class Interrupted(FFAdaptError):
    """A long command was interrupted (Ctrl-C, SIGTERM) after keeping what it had finished.

    The message says what was kept and where (the CLI exits with 130, or 143 for SIGTERM).
    """


class BackendUnavailable(FFAdaptError):
    """The compiled backend was asked for where it is not built.

    The message says how to build it.
    """


class CoreError(FFAdaptError, RuntimeError):
    """The compiled core (``ffadapt._core``) failed where the Python side did not refuse.

    The Python side did not refuse the input beforehand; the message is the core's, on one
    line.
    """


class RunFileError(FFAdaptError):
    """A run file (``trajectory.npz``) is missing keys, has wrong shapes or non-finite data.

    Attributes:
        path: the run file.
        problem: what is wrong, in one line.
    """

    def __init__(self, path: object, problem: str) -> None:
        """Keep ``path`` (as a string) and ``problem``; the message is ``"PATH: PROBLEM"``."""
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")
