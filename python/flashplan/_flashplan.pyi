"""Type stubs of the native module (python/src). Arrays are float64 unless noted; a joint
vector has shape (7,), a batch (N, 7)."""
from os import PathLike
from typing import Any, Optional, Sequence, Union, overload

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike
F64 = npt.NDArray[np.float64]
Bools = npt.NDArray[np.bool_]
Path = Union[str, PathLike]

class Robot:
    """The Panda with an end effector (catcher, hand, none) and a limit profile (paper, franka)."""

    def __init__(self, end_effector: str = "catcher", limits: str = "paper") -> None: ...
    @property
    def dof(self) -> int:
        """Joint count (7)."""
    @property
    def end_effector(self) -> str: ...
    @property
    def limits(self) -> str: ...
    @property
    def lower(self) -> F64:
        """Lower position limits (rad), (7,)."""
    @property
    def upper(self) -> F64:
        """Upper position limits (rad), (7,)."""
    @property
    def velocity_limits(self) -> F64:
        """Velocity limits of the profile (rad/s), (7,)."""
    @property
    def torque_limits(self) -> F64:
        """Torque limits of the profile (Nm), (7,)."""
    @property
    def ready(self) -> F64:
        """A collision-free ready configuration, (7,)."""
    @property
    def default_floor_z(self) -> float:
        """The default floor height (m), just below the base."""
    def within_limits(self, q: ArrayLike) -> Union[bool, Bools]:
        """Whether q (7,) / each row of Q (N, 7) is within the position limits."""
    def fk(self, q: ArrayLike) -> F64:
        """End-effector pose as a 4 x 4 homogeneous matrix: (4, 4) for (7,), (N, 4, 4) for (N, 7)."""
    def frames(self, q: ArrayLike) -> F64:
        """Every frame's pose for q (7,): (8, 4, 4), the base, then the frame after each joint."""
    def jacobian(self, q: ArrayLike) -> F64:
        """End-effector geometric Jacobian, world frame, rows linear then angular: (6, 7) or (N, 6, 7)."""
    def rnea(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> F64:
        """Inverse dynamics tau = M(q) qdd + C(q, qd) qd + g(q) (Nm): (7,) or (N, 7)."""
    def aba(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> F64:
        """Forward dynamics qdd = M(q)^-1 (tau - C(q, qd) qd - g(q)): (7,) or (N, 7)."""
    def gravity(self, q: ArrayLike) -> F64:
        """Gravity torques g(q) (Nm): (7,) or (N, 7)."""
    def crba(self, q: ArrayLike) -> F64:
        """Joint-space mass matrix M(q): (7, 7) or (N, 7, 7)."""
    def ik(
        self, pose: ArrayLike, seed: Optional[ArrayLike] = None, solutions: int = 1, checker: Optional["Checker"] = None
    ) -> F64:
        """Up to `solutions` configurations reaching the 4 x 4 pose, nearest to `seed` first: (K, 7).
        With `checker`, collision-free ones only. ValueError says why there is none."""

class Scene:
    """Obstacles: axis-aligned boxes, rotated boxes, cylinders, capsules, spheres, an optional floor."""

    def __init__(
        self,
        boxes: Optional[Sequence[Any]] = None,
        obstacles: Optional[Sequence[dict]] = None,
        floor_z: Optional[float] = ...,
    ) -> None:
        """`boxes`: (center, size) pairs or {"center", "size"} dicts (FULL side lengths, m);
        `obstacles`: query-file v2 dicts ({"type": "box" | "cylinder" | "capsule" | "sphere", ...});
        `floor_z`: the floor's height (default: just below the base), None for no floor."""
    def add_box(self, center: ArrayLike, size: ArrayLike) -> None:
        """An axis-aligned box (centre, FULL side lengths; m)."""
    def add_rotated_box(self, center: ArrayLike, size: ArrayLike, quaternion_xyzw: Optional[ArrayLike] = None) -> None:
        """A box with any rotation (unit quaternion x, y, z, w; body to world)."""
    def add_cylinder(
        self, center: ArrayLike, radius: float, length: float, quaternion_xyzw: Optional[ArrayLike] = None
    ) -> None:
        """A solid cylinder along its local z axis (flat ends at +-length/2)."""
    def add_capsule(
        self, center: ArrayLike, radius: float, length: float, quaternion_xyzw: Optional[ArrayLike] = None
    ) -> None:
        """A segment of `length` along the local z axis plus hemispherical caps of `radius`."""
    def add_sphere(self, center: ArrayLike, radius: float) -> None: ...
    @property
    def boxes(self) -> list[dict]: ...
    @property
    def obstacles(self) -> list[dict]: ...
    @property
    def floor_z(self) -> Optional[float]: ...
    def __len__(self) -> int: ...

class Checker:
    """The collision checker of one robot in one scene."""

    def __init__(self, robot: Robot, scene: Scene, resolution: Optional[float] = None) -> None:
        """`resolution`: the largest joint step (rad, max-norm) between checked configurations of a motion (0.02)."""
    @property
    def resolution(self) -> float: ...
    @overload
    def is_valid(self, q: Sequence[float]) -> bool: ...
    @overload
    def is_valid(self, q: ArrayLike) -> Union[bool, Bools]:
        """q (7,): a bool; Q (N, 7): a bool array (N,). Valid: within the limits and collision-free."""
    def is_motion_valid(self, a: ArrayLike, b: ArrayLike) -> Union[bool, Bools]:
        """The straight motion a -> b at the checker's resolution, ends included."""
    def contacts(self, q: ArrayLike) -> list[dict]:
        """Every contact at q: {"link", "kind" (joint_limit, floor, box, obstacle, self), "index" / "other" / "joint", "depth"}."""
    def clearance(self, q: ArrayLike) -> float:
        """Smallest signed distance to the obstacles or the robot itself (m; negative when penetrating)."""
    def is_motion_certified(self, a: ArrayLike, b: ArrayLike) -> Union[bool, Bools]:
        """The straight motion a -> b collision-free in continuous time (certified, not sampled)."""
    def validate(
        self, plan: "Plan", q_init: Optional[ArrayLike] = None, q_goal: Optional[ArrayLike] = None, certified: bool = False
    ) -> dict:
        """As `flashplan validate --results [--certified]`: {"path_valid", "executed_curve_valid",
        "starts_and_ends_right"[, "executed_curve_certified"]}."""

class Curve:
    """The executed curve of a plan over s in [0, 1]."""

    def __call__(self, s: Union[float, ArrayLike]) -> tuple[F64, F64, F64]:
        """q, dq/ds, d2q/ds2: (7,) each for a number, (M, 7) each for M values."""
    @property
    def kind(self) -> str:
        """spline or polyline."""
    @property
    def knots(self) -> F64: ...
    def is_valid(self, checker: Checker) -> bool:
        """The whole curve collision-free and within the limits (checked densely)."""
    def is_certified(self, checker: Checker) -> bool:
        """The whole curve collision-free and within the limits in continuous time."""

class Plan:
    """A planning call's answer."""

    @property
    def success(self) -> bool: ...
    @property
    def status(self) -> str:
        """solved, invalid_start, invalid_goal, timeout or predicted_infeasible."""
    @property
    def planner(self) -> str: ...
    @property
    def path(self) -> F64:
        """Waypoints q_init .. q_goal, (K, 7); (0, 7) without a plan."""
    @property
    def planning_time_us(self) -> float:
        """The planner's own time (us)."""
    @property
    def path_length(self) -> float: ...
    @property
    def iterations(self) -> int: ...
    @property
    def validity_checks(self) -> int: ...
    @property
    def stage(self) -> Optional[str]:
        """The verified planner's stage that answered (None for the other planners)."""
    @property
    def stage_us(self) -> dict[str, float]: ...
    @property
    def feasibility(self) -> Optional[float]: ...
    @property
    def curve(self) -> Optional[Curve]:
        """The executed curve, a callable `q, qd, qdd = curve(s)`; None without a plan."""

def plan(
    q_init: ArrayLike,
    q_goal: ArrayLike,
    scene: Union[Scene, Checker],
    planner: str = "flashplan-verified",
    robot: Optional[Robot] = None,
    deadline: float = 0.002,
    seed: int = 0,
    simplify: bool = False,
) -> Plan:
    """Plans q_init -> q_goal with any planner `flashplan plan` accepts; `deadline` (s) is the verified
    planner's deadline and the classical planners' time limit; same seed, same plan. flashplan-verified's
    plans are certified collision-free in continuous time; the classical planners' are checked every
    0.02 rad (`Checker.validate(plan, certified=True)` certifies any plan)."""

def plan_many(
    q_inits: ArrayLike,
    q_goals: ArrayLike,
    scenes: Union[Scene, Checker, Sequence[Union[Scene, Checker]]],
    planner: str = "flashplan-verified",
    robot: Optional[Robot] = None,
    deadline: float = 0.002,
    seed: int = 0,
    simplify: bool = False,
) -> list[Plan]:
    """Row k of (N, 7) q_inits / q_goals with seed + k, on every core with the GIL released."""

def planner_names() -> list[str]: ...

class TimeScaling:
    """Uniform time scaling: T* and the binding joint and constraint; call it with t (s)."""

    t_star: float
    binding_joint: int
    binding: str
    t_torque: float
    t_velocity: float
    def __call__(self, t: Union[float, ArrayLike]) -> tuple[F64, F64, F64]:
        """q, qd, qdd at time t (s)."""

def time_scale(curve: Curve, robot: Optional[Robot] = None, alpha: float = 1.0) -> TimeScaling:
    """T* with the torque limits times alpha and the velocity limits (SPEC 5)."""

class TimeOptimal:
    """The time-optimal execution of a curve (TOPP-RA); call it with t (s)."""

    @property
    def duration(self) -> float: ...
    @property
    def grid_times(self) -> F64: ...
    def __call__(self, t: Union[float, ArrayLike]) -> tuple[F64, F64, F64]:
        """q, qd, qdd at time t (s)."""

def time_optimal(curve: Curve, robot: Optional[Robot] = None, torque_fraction: float = 1.0) -> TimeOptimal: ...

class Simulator:
    """The arm under commanded torques (RK4 on ABA), joints stopped at their limits."""

    def __init__(self, robot: Robot, q: ArrayLike, qd: Optional[ArrayLike] = None, dt: float = ...) -> None: ...
    def step(self, tau: ArrayLike, checker: Optional[Checker] = None) -> str:
        """ok, collision or joint_limit."""
    @property
    def q(self) -> F64: ...
    @property
    def qd(self) -> F64: ...
    @property
    def t(self) -> float: ...
    @property
    def dt(self) -> float: ...

class Episode:
    """One catching episode: outcome, times, and the recorded motion."""

    @property
    def outcome(self) -> str: ...
    @property
    def caught(self) -> bool: ...
    @property
    def planner(self) -> str: ...
    @property
    def speed_x(self) -> float: ...
    @property
    def intercept(self) -> F64: ...
    @property
    def t_arr(self) -> float: ...
    @property
    def t_plan(self) -> float: ...
    @property
    def t_star(self) -> float: ...
    @property
    def goals(self) -> int: ...
    @property
    def distance(self) -> float: ...
    @property
    def angle_deg(self) -> float: ...
    @property
    def replans(self) -> int: ...
    @property
    def replans_dropped(self) -> int: ...
    @property
    def perception_noise(self) -> float: ...
    @property
    def t(self) -> F64:
        """Sample times from perception (s), (M,)."""
    @property
    def q(self) -> F64:
        """(M, 7)."""
    @property
    def tau(self) -> F64:
        """Commanded torques (Nm), (M, 7)."""
    @property
    def ball(self) -> F64:
        """Ball positions (m), (M, 3)."""

def catch_episode(
    planner: str = "flashplan-verified",
    seed: int = 0,
    index: int = 0,
    timing: str = "topp",
    every: int = 10,
    perception_noise: float = 0.0,
    replan: bool = False,
) -> Episode:
    """Baseline throw `index` of `flashplan catch --seed SEED`, planned live; with
    `perception_noise` (m) the ball is estimated from noisy 200 Hz observations, with `replan`
    the arm re-plans from its moving state as the estimate moves."""

class Query:
    id: int
    scene: Scene
    straight_line_valid: Optional[bool]
    def __init__(self, id: int, q_init: ArrayLike, q_goal: ArrayLike, scene: Scene) -> None: ...
    @property
    def q_init(self) -> F64: ...
    @property
    def q_goal(self) -> F64: ...

def load_queries(path: Path) -> list[Query]:
    """A query file, as every command reads it."""

def save_queries(path: Path, queries: Sequence[Query], name: str = "python", seed: int = 0) -> None: ...

class Result:
    """One entry of a results file."""

    @property
    def id(self) -> int: ...
    @property
    def planner(self) -> str: ...
    @property
    def success(self) -> bool: ...
    @property
    def status(self) -> str: ...
    @property
    def stage(self) -> Optional[str]: ...
    @property
    def path(self) -> F64: ...
    @property
    def curve(self) -> Optional[Curve]: ...

def load_results(path: Path) -> list[Result]: ...
def save_results(
    path: Path,
    plans: Sequence[Plan],
    ids: Optional[Sequence[int]] = None,
    queries: str = "",
    robot: Optional[Robot] = None,
    deadline: float = 0.002,
    seed: int = 0,
) -> None:
    """A results file as `flashplan plan` writes it."""

class Dataset:
    """An expert dataset (dataset.safetensors + meta.json)."""

    def __len__(self) -> int: ...
    @property
    def id(self) -> npt.NDArray[np.uint64]: ...
    @property
    def split(self) -> list[str]: ...
    @property
    def feasible(self) -> Bools: ...
    @property
    def context(self) -> npt.NDArray[np.float32]:
        """(N, 8, 7)."""
    @property
    def grid(self) -> npt.NDArray[np.float32]:
        """(N, 64, 64)."""
    @property
    def s(self) -> npt.NDArray[np.float32]: ...
    @property
    def q(self) -> F64: ...
    @property
    def q_init(self) -> F64: ...
    @property
    def q_goal(self) -> F64: ...
    @property
    def scenes(self) -> list[Scene]: ...
    @property
    def meta(self) -> dict: ...
    def subset(self, indices: Sequence[int]) -> "Dataset": ...
    def save(self, dir: Path) -> None: ...

def load_dataset(dir: Path) -> Dataset: ...
