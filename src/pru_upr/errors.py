"""The package's exception tree.

Every error the package raises on bad input derives from :class:`PruUprError`, and the
classes that reject a value also derive from :class:`ValueError`, so callers that already catch
``ValueError`` keep working. Each class carries the numbers that explain it as attributes.
"""

from __future__ import annotations

from typing import Any


class PruUprError(Exception):
    """Base class of every error raised by pru-upr."""


class ParameterError(PruUprError, ValueError):
    """A parameter set is malformed or describes a robot that cannot exist.

    Attributes:
        field: Dotted name of the offending field (``"geometry.l1"``), or ``None``.
        value: The offending value, when there is one.
    """

    def __init__(self, message: str, *, field: str | None = None, value: Any = None) -> None:
        super().__init__(message)
        self.field = field
        self.value = value


class InputError(PruUprError, ValueError):
    """An array argument has the wrong shape or holds NaN or infinity.

    Attributes:
        name: Name of the argument.
        shape: Shape that was received.
    """

    def __init__(self, message: str, *, name: str = "", shape: tuple[int, ...] | None = None) -> None:
        super().__init__(message)
        self.name = name
        self.shape = shape


class BudgetError(InputError):
    """A job is larger than its budget; refused before anything was allocated (:mod:`pru_upr.budget`).

    Attributes:
        items: Number of items the job needs (grid points, RK4 steps, samples).
        limit: The budget: most items accepted.
        bytes: Estimated peak memory of the job (bytes).
        seconds: Estimated wall time of the job (s).
        option: The argument or command-line option that raises the budget.
    """

    def __init__(
        self,
        message: str,
        *,
        name: str = "",
        items: float = 0.0,
        limit: int = 0,
        bytes: float = 0.0,
        seconds: float = 0.0,
        option: str = "",
    ) -> None:
        super().__init__(message, name=name)
        self.items = items
        self.limit = limit
        self.bytes = bytes
        self.seconds = seconds
        self.option = option


class WorkspaceError(PruUprError, ValueError):
    """A pose or an actuator vector lies outside the reachable workspace.

    Attributes:
        limb: Limb number (1, 2 or 3) whose condition failed, or ``None``.
        condition: Short name of the failed condition (``"reach"``, ``"actuator_limit"``, ...).
        value: The value that broke the limit.
        limit: The limit it broke.
        index: Index of the first bad sample in a batch, or ``None`` for a single pose.
    """

    def __init__(
        self,
        message: str,
        *,
        limb: int | None = None,
        condition: str = "",
        value: float | None = None,
        limit: float | tuple[float, float] | None = None,
        index: int | None = None,
    ) -> None:
        super().__init__(message)
        self.limb = limb
        self.condition = condition
        self.value = value
        self.limit = limit
        self.index = index

    def restated(self, message: str, index: int | None = None) -> WorkspaceError:
        """The same error (limb, condition, value, limit) with a caller's message and sample index."""
        return WorkspaceError(
            message,
            limb=self.limb,
            condition=self.condition,
            value=self.value,
            limit=self.limit,
            index=self.index if index is None else index,
        )


class SingularityError(PruUprError, ValueError):
    """A pose is at (or numerically too close to) a singular configuration.

    Attributes:
        kind: ``"actuator"`` (J_d loses rank) or ``"parallel"`` (the platform gains a freedom).
        condition_number: Condition number of the matrix that lost rank.
        limit: Largest condition number accepted.
        index: Index of the first bad sample in a batch, or ``None``.
    """

    def __init__(
        self,
        message: str,
        *,
        kind: str = "",
        condition_number: float = float("inf"),
        limit: float = float("inf"),
        index: int | None = None,
    ) -> None:
        super().__init__(message)
        self.kind = kind
        self.condition_number = condition_number
        self.limit = limit
        self.index = index


class ConvergenceError(PruUprError, ValueError):
    """An iterative solve (forward kinematics, loop closure) did not converge.

    Attributes:
        residual: Norm of the residual at the last iterate.
        tolerance: Tolerance that was asked for.
        iterations: Number of iterations performed.
    """

    def __init__(
        self, message: str, *, residual: float = float("nan"), tolerance: float = 0.0, iterations: int = 0
    ) -> None:
        super().__init__(message)
        self.residual = residual
        self.tolerance = tolerance
        self.iterations = iterations


class TrajectoryError(PruUprError, ValueError):
    """A trajectory is malformed: non-increasing time, bad shapes, non-finite values, bad file rows.

    Attributes:
        index: Index (or file line number, when ``line`` is set) of the first bad sample.
        line: Line number in the file the trajectory came from, or ``None``.
    """

    def __init__(self, message: str, *, index: int | None = None, line: int | None = None) -> None:
        super().__init__(message)
        self.index = index
        self.line = line


class DescriptionError(PruUprError, ValueError):
    """A URDF or loop-closure sidecar is malformed or refers to frames that do not exist.

    Attributes:
        path: File that was read, or ``None``.
        element: The element or key that is wrong.
        available: Names that do exist (frames, joints), when that helps.
    """

    def __init__(
        self,
        message: str,
        *,
        path: str | None = None,
        element: str = "",
        available: tuple[str, ...] = (),
    ) -> None:
        super().__init__(message)
        self.path = path
        self.element = element
        self.available = available


class IdentificationError(PruUprError, ValueError):
    """Measured data cannot determine the dynamic parameters (too few excited directions).

    Attributes:
        rank: Rank of the data's base regressor.
        expected: Number of base parameters.
        undetermined: Names of the base parameters the data leave undetermined.
    """

    def __init__(
        self, message: str, *, rank: int = 0, expected: int = 0, undetermined: tuple[str, ...] = ()
    ) -> None:
        super().__init__(message)
        self.rank = rank
        self.expected = expected
        self.undetermined = undetermined


class ViewerError(PruUprError):
    """The viewer could not start, bind its port, or render."""


class MissingDependencyError(PruUprError, ImportError):
    """An optional dependency is not installed.

    Attributes:
        package: The distribution to install (``mujoco``).
        extra: The package's extra that installs it (``pip install 'pru-upr[<extra>]'``).
    """

    def __init__(self, message: str, *, package: str = "", extra: str = "") -> None:
        super().__init__(message)
        self.package = package
        self.extra = extra


def single_state_message(exc: Exception) -> str:
    """The message of an error about one state, without the batch's ``sample i`` in front.

    The checks take batches and name the first bad sample; a simulation's stop reason is about
    the one state it stopped at, where "sample 0" would name nothing.
    """
    text = str(exc)
    head, _, rest = text.partition(" ")
    index, _, tail = rest.partition(" ")
    return tail if head == "sample" and index.isdigit() and tail else text


class ClusterError(PruUprError, ConnectionError):
    """A Dask cluster cannot be reached or used (a scheduler address that does not answer).

    Attributes:
        address: The scheduler address that was tried.
        timeout: The connect timeout (s).
    """

    def __init__(self, message: str, *, address: str = "", timeout: float = 0.0) -> None:
        super().__init__(message)
        self.address = address
        self.timeout = timeout


class StoreError(PruUprError, ValueError):
    """A study store cannot be used: written by another study, incomplete, or not a store.

    Attributes:
        path: The store's folder.
        key: What differs or is wrong (``"space"``, ``"task"``, ``"seed"``, ...).
    """

    def __init__(self, message: str, *, path: str = "", key: str = "") -> None:
        super().__init__(message)
        self.path = path
        self.key = key
