"""What a replay shows: the runs found under a path, their URDF and its visual model."""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .._capture import native_message, native_stderr
from ..analysis.runfile import RUN_FILE_NAME, Run, load_run
from ..exceptions import RunFileError, URDFError
from ..robot import urdf as U
from ..validation import check_path, input_problem

#: the URDF a run directory holds (written by ``ffadapt simulate``)
URDF_FILE_NAME = "robot.urdf"
#: sub-directories of a comparison, shown in this order (others follow, sorted)
COMPARISON_ORDER = ("adaptive", "non_adaptive")
#: frames per second of replayed time chosen by the automatic stride
DEFAULT_FPS = 30.0  # [1/s]
#: the only interface the live server listens on
LOCALHOST = "127.0.0.1"
#: first port tried for the live server when none is given, and how many after it
DEFAULT_PORT, PORT_ATTEMPTS = 7000, 100


@dataclass
class ReplayRun:
    """A run to replay: its name in the scene, its data and the URDF it was simulated with."""

    name: str
    run: Run
    urdf: Path
    source: Path | None = None  # the run file it was read from


def find_runs(
    path: str | os.PathLike[str], urdf: str | os.PathLike[str] | None = None
) -> list[ReplayRun]:
    """The runs under ``path``, with their URDF.

    ``path`` may be a run file, a run directory (holding ``trajectory.npz``), or a
    comparison directory whose sub-directories are run directories. The URDF is ``urdf`` if
    given, else ``robot.urdf`` in the run directory or in its parent.

    Raises:
        RunFileError: ``path`` does not exist, holds no run, or a run file is invalid.
        URDFError: no URDF found.
    """
    path = Path(check_path(path, "run"))
    if urdf is not None:
        check_path(urdf, "urdf")
    problem = input_problem(path, directory=True)
    if problem is not None:  # missing, /dev/null, a FIFO, a name the system refuses
        if problem.startswith("not a regular file"):
            problem = f"{problem.removeprefix('not a regular file (').rstrip(')')}, not a run file "
            problem += "or a run directory"
        raise RunFileError(path, problem)
    if path.is_file():
        files = [path]
    elif (path / RUN_FILE_NAME).is_file():
        files = [path / RUN_FILE_NAME]
    else:
        try:
            subs = [p for p in path.iterdir() if (p / RUN_FILE_NAME).is_file()]
        except OSError as e:
            raise RunFileError(path, f"cannot be read: {e.strerror or e}") from e
        rank = {name: i for i, name in enumerate(COMPARISON_ORDER)}
        subs.sort(key=lambda p: (rank.get(p.name, len(rank)), p.name))
        files = [p / RUN_FILE_NAME for p in subs]
        if not files:
            raise RunFileError(
                path, f"no {RUN_FILE_NAME} in it or in its sub-directories (not a run directory)"
            )
    runs = []
    for f in files:
        name = f.parent.resolve().name if f.name == RUN_FILE_NAME else f.stem
        runs.append(ReplayRun(name, load_run(f), _find_urdf(f, urdf), f))
    return runs


def _find_urdf(run_file: Path, urdf: str | os.PathLike[str] | None) -> Path:
    if urdf is not None:
        p = Path(urdf)
        problem = input_problem(p)
        if problem is not None:
            raise URDFError(p, problem)
        return p
    for folder in (run_file.parent, run_file.parent.parent):
        if (folder / URDF_FILE_NAME).is_file():
            return folder / URDF_FILE_NAME
    raise URDFError(
        run_file.parent, f"no {URDF_FILE_NAME} here or in the parent folder; pass --urdf"
    )


def load_visual_model(
    urdf: Path, joint_names: Sequence[str]
) -> tuple[pin.Model, pin.GeometryModel]:
    """Free-flyer model rooted at the URDF's root link and its visual geometry.

    Raises:
        URDFError: the URDF cannot be parsed, or its joints are not ``joint_names``.
    """
    parsed = U.read_urdf(urdf)
    U.validate_structure(parsed, str(urdf))  # bounded, one tree: safe to build
    with warnings.catch_warnings():  # as the simulation read it: a continuous joint has one
        warnings.simplefilter("ignore")  # coordinate (a revolute joint without limits)
        U.fill_missing_limits(parsed, str(urdf))
    try:
        xml = U.to_xml(parsed)
        with warnings.catch_warnings(), native_stderr() as chatter:
            warnings.simplefilter("ignore")
            model = pin.buildModelFromXML(xml, pin.JointModelFreeFlyer())
            visual = pin.buildGeomFromUrdfString(model, xml, pin.GeometryType.VISUAL)
    except (OSError, ValueError, RuntimeError) as e:
        first = native_message(e)  # without the library's source paths
        detail = chatter.first_line().removeprefix("Error:").strip()
        raise URDFError(
            urdf, f"cannot build the Pinocchio model: {first}" + (f" ({detail})" if detail else "")
        ) from e
    names = list(model.names)[2:]  # universe, free flyer, then the joints in URDF order
    if names != list(joint_names):
        raise URDFError(
            urdf, f"joints {names} do not match the run's joint_names {list(joint_names)}"
        )
    if model.nq != 7 + len(names):  # a joint of several coordinates (planar, floating)
        raise URDFError(
            urdf, f"joints {names} have {model.nq - 7} coordinates, not one each as in the run"
        )
    return model, visual


def auto_stride(run: Run, fps: float = DEFAULT_FPS) -> int:
    """Stride giving about ``fps`` frames per second of run time (at least 1).

    At most the number of samples: a run whose samples are closer than any frame (a step
    of 5e-324 s) is shown from its first sample to its last.
    """
    if run.num_samples < 2:
        return 1
    dt = float(np.median(np.diff(run.t)))
    with np.errstate(all="ignore"):
        ratio = 1.0 / (fps * dt)
    if not (math.isfinite(ratio) and ratio < run.num_samples):
        return max(1, run.num_samples - 1)
    return max(1, round(ratio))
