"""The ``bakgrasp`` command: score grasps on a mesh or a depth image, and run ask/tell grasp sessions.

    bakgrasp score MESH --task pour --top 10 [--json]
    bakgrasp plan --depth D.png --intrinsics K.json --camera-pose T.json --task pour [--json]
    bakgrasp session new FILE (--mesh M | --cloud C | --depth D --intrinsics K --camera-pose T) --task T
                               [--method bak] [--seed N] [--trials N]
    bakgrasp session ask FILE [--json]          # the grasp to execute next
    bakgrasp session tell FILE SCORE            # its 0–4 score
    bakgrasp session show FILE [--json] [--picture P.png]

``--model`` everywhere: a model file or an MLflow URI (``runs:/<id>/model``, ``models:/bakgrasp-togcnn/<v>``);
default ``paths.model`` of ``conf/``, the pipeline's ``data/model/model.pt``.  Poses are 4 × 4 gripper poses
in the input's frame (the mesh or cloud file's; a depth image's camera-pose world).  Every failure is one
line on stderr naming the file or value, exit 2; ``--unchecked`` rankings none of whose grasps passed the checks exit 3.
Shell completion: ``eval "$(_BAKGRASP_COMPLETE=bash_source bakgrasp)"`` (zsh: ``zsh_source``).
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
from pathlib import Path

import click
import numpy as np
from filelock import Timeout

from . import catalog
from .errors import InputError


def _fail(msg: str) -> None:
    click.echo(f"bakgrasp: error: {msg}", err=True)
    sys.exit(2)


def _planner(model: str | None, workspace: str | None = None):
    # lazy: torch and open3d load only for a command that needs them (fast --help and completion)
    from .planner import Planner

    over = [] if workspace is None else [f"planner.workspace={workspace}"]
    return Planner.load(model, over)


def _table(rows: list[dict]) -> str:
    head = f"{'#':>3} {'xi1':>6} {'xi2':>6} {'xi3':>6} {'zeta':>6}  {'point (input units)':^29} {'roll°':>6} {'d':>8}"
    lines = [head, "-" * len(head)]
    for r in rows:
        p = ", ".join(f"{v:+.4g}" for v in r["point"])
        lines.append(
            f"{r.get('rank', r.get('trial', 0) + 1):>3} {r['xi1']:6.3f} {r['xi2']:6.3f} {r['xi3']:6.3f} "
            f"{r['zeta']:6.3f}  {'(' + p + ')':^29} {np.degrees(r['roll']):6.1f} {r['standoff']:8.4g}"
        )
    return "\n".join(lines)


class _Guard(click.Group):
    """Every InputError (and a bad file in general) is one line and exit status 2."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except InputError as exc:
            _fail(str(exc))
        except (OSError, ValueError) as exc:
            _fail(f"{type(exc).__name__}: {exc}")


task_option = click.option("--task", required=True, type=click.Choice(catalog.TASKS), help="the task to grasp for")
model_option = click.option(
    "--model",
    default=None,
    help="trained model: a file or an MLflow URI (runs:/<id>/model, models:/bakgrasp-togcnn/<v>)  "
    "[default: $BAKGRASP_MODEL; a session: the model it was started with; in a bakgrasp project: its "
    "data/model/model.pt]",
)
json_option = click.option("--json", "as_json", is_flag=True, help="machine-readable output")
picture_option = click.option(
    "--picture", type=click.Path(dir_okay=False), help="PNG: the object with the top grippers by score, two views"
)


def _picture(planner, ranking, path: str | None, by: str | None) -> None:
    if path:
        # lazy: matplotlib loads only for a picture
        from .planner.figures import ranking_picture

        ranking_picture(ranking, planner.gripper, Path(path), by or planner.settings.rank_by)
        click.echo(f"picture: {path}", err=True)


def ros_options(frame_default: str):
    """--format (table | json | ros), --frame-id and --approach of the ranking commands."""

    def wrap(f):
        f = click.option(
            "--approach",
            default=0.10,
            show_default=True,
            type=click.FloatRange(min=0),
            help="ros: the pre-grasp pose's distance back along the approach (m)",
        )(f)
        f = click.option(
            "--frame-id", default=frame_default, show_default=True, help="ros: the poses' header.frame_id"
        )(f)
        return click.option(
            "--format",
            "fmt",
            default="table",
            show_default=True,
            type=click.Choice(["table", "json", "ros"]),
            help="ros: geometry_msgs/PoseStamped fields (position in metres, quaternion x, y, z, w) with the "
            "pre-grasp pose",
        )(f)

    return wrap


units_option = click.option("--units", default="m", show_default=True, help="mesh/cloud units: m, cm, mm or a factor")
workspace_option = click.option(
    "--workspace", default=None, help="world box [[x0,x1],[y0,y1],[z0,z1]] (m) to look for the object in"
)


@click.group(cls=_Guard, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="bakgrasp", prog_name="bakgrasp")
def main() -> None:
    """Task-oriented grasping: the TOG-CNN's ranked grasps and BO-BAK sessions for a robot."""


unchecked_option = click.option(
    "--unchecked", is_flag=True, help="when no candidate passes the checks, rank the misses anyway (marked, exit 3)"
)


def _print_ranking(r, as_json: bool, ros: tuple[str, str, float] | None = None, name: str | None = None) -> bool:
    """The ranking as a table, JSON, or (``ros`` = (format, frame id, pre-grasp distance)) PoseStamped
    fields per grasp (``name``: the observation's, one of a batch); whether a grasp passed the checks."""
    rows = r.records()
    passed = int(r.perception.keep.sum())
    tag = {} if name is None else {"observation": name}
    if ros is not None and ros[0] == "ros":
        grasps = r.ros(ros[1], ros[2])
        click.echo(json.dumps({**tag, "task": r.task, "frame_id": ros[1], "grasps": grasps, "checked": passed}))
    elif as_json or (ros is not None and ros[0] == "json"):
        click.echo(json.dumps({**tag, "task": r.task, "grasps": rows, "checked": passed, "seconds": r.seconds}))
    else:
        click.echo(
            ("" if name is None else f"{name}: ")
            + f"{len(rows)} grasps for {r.task} (of {len(r.perception.candidates)} candidates, "
            f"{passed} pass the checks):"
        )
        click.echo(_table(rows))
    if passed == 0:
        click.echo(
            f"bakgrasp: warning: {name or 'no grasp above'}: none passed the checks on the reconstruction", err=True
        )
    return passed > 0


def _done(checked: bool) -> None:
    if not checked:
        sys.exit(3)


@main.command()
@click.argument("observations", nargs=-1, required=True, type=click.Path(dir_okay=False))
@task_option
@click.option("--top", default=10, show_default=True, type=click.IntRange(min=1), help="how many grasps to list")
@click.option(
    "--by",
    default=None,
    type=click.Choice(["xi1", "xi2", "xi3", "zeta_xi2"]),
    help="order: xi1|xi2|xi3 (the paper's: the pool of zeta > 0.5 by that score) or zeta_xi2 (zeta * xi2)  "
    "[default: planner.rank_by]",
)
@units_option
@click.option("--no-table", is_flag=True, help="a cloud of the object alone (no table in it)")
@workspace_option
@unchecked_option
@model_option
@json_option
@ros_options("object")
@picture_option
def score(
    observations, task, top, by, units, no_table, workspace, unchecked, model, as_json, fmt, frame_id, approach, picture
):
    """Rank grasps on meshes (obj/stl/ply/off) or point clouds (ply/pcd): several files in one call share the
    loaded model (with --json or --format ros: one JSON object per line, each naming its file; a file that
    fails is reported on one line and the rest go on, exit 2 at the end)."""
    # lazy: torch and open3d load only for a command that needs them (fast --help and completion)
    from .planner.observation import CloudObservation, MeshObservation, as_observation

    planner = _planner(model, workspace)
    batch, checked, failed = len(observations) > 1, True, []
    for k, observation in enumerate(observations):
        try:
            obs = as_observation(observation)
            obs = (
                MeshObservation(obs.path, units)
                if isinstance(obs, MeshObservation)
                else CloudObservation(obs.path, units, table=not no_table)
            ).check()
            ranking = planner.rank(obs, task, top=top, by=by, unchecked=unchecked)
        except InputError as exc:
            if not batch:
                raise
            click.echo(f"bakgrasp: error: {exc}", err=True)
            failed.append(observation)
            continue
        pic = picture if not (batch and picture) else str(Path(picture).with_name(f"{Path(picture).stem}-{k + 1}.png"))
        _picture(planner, ranking, pic, by)
        checked &= _print_ranking(ranking, as_json, (fmt, frame_id, approach), observation if batch else None)
    if failed:
        sys.exit(2)
    _done(checked)


@main.command()
@click.option("--depth", required=True, type=click.Path(dir_okay=False), help="16-bit PNG (mm) or .npy (m)")
@click.option("--intrinsics", required=True, type=click.Path(dir_okay=False), help="JSON {width,height,fx,fy,cx,cy}")
@click.option("--camera-pose", required=True, type=click.Path(dir_okay=False), help="JSON 4x4 optical->world")
@task_option
@click.option("--top", default=10, show_default=True, type=click.IntRange(min=1), help="how many grasps to list")
@workspace_option
@unchecked_option
@model_option
@json_option
@ros_options("world")
@picture_option
def plan(
    depth, intrinsics, camera_pose, task, top, workspace, unchecked, model, as_json, fmt, frame_id, approach, picture
):
    """Rank grasps seen in a depth image (the table is found and removed)."""
    # lazy: torch and open3d load only for a command that needs them (fast --help and completion)
    from .planner.observation import DepthObservation

    obs = DepthObservation(Path(depth), Path(intrinsics), Path(camera_pose)).check()
    planner = _planner(model, workspace)
    ranking = planner.rank(obs, task, top=top, unchecked=unchecked)
    _picture(planner, ranking, picture, None)
    _done(_print_ranking(ranking, as_json, (fmt, frame_id, approach)))


@main.command()
@click.option("--host", default="127.0.0.1", show_default=True, help="address to listen on (0.0.0.0: every one)")
@click.option("--port", default=8765, show_default=True, type=click.IntRange(1, 65535), help="TCP port to listen on")
@click.option(
    "--root",
    default=".",
    show_default=True,
    type=click.Path(file_okay=False, exists=True),
    help="the folder every path in a request is relative to (and must stay inside)",
)
@model_option
def serve(host, port, root, model):
    """Serve the planner over HTTP + JSON, the model loaded once, with the operator page at / (API at /docs)."""
    # lazy: FastAPI, uvicorn and torch load only for the service
    import uvicorn

    # lazy: the service module imports FastAPI
    from .planner.service import create_app

    app = create_app(_planner(model), Path(root))
    click.echo(f"bakgrasp serve: http://{host}:{port}/  (API: /docs; root {Path(root).resolve()})", err=True)
    uvicorn.run(app, host=host, port=port, log_level="warning")


@main.group()
def session() -> None:
    """Ask/tell BO-BAK sessions over a session file (persisted after every call)."""


@session.command("new")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--mesh", type=click.Path(dir_okay=False), help="the object as a mesh (obj/stl/ply/off), z up")
@click.option("--cloud", type=click.Path(dir_okay=False), help="the scene as a point cloud (ply/pcd), z up")
@click.option("--depth", type=click.Path(dir_okay=False), help="a depth image: 16-bit PNG (mm) or .npy (m); 0 = none")
@click.option("--intrinsics", type=click.Path(dir_okay=False), help="with --depth: JSON {width,height,fx,fy,cx,cy}")
@click.option(
    "--camera-pose", type=click.Path(dir_okay=False), help="with --depth: JSON 4x4 camera (optical frame) -> world"
)
@task_option
@click.option(
    "--method",
    default="bak",
    show_default=True,
    type=click.Choice(["se", "phi", "sum", "bak", "random", "pibo", "bak_pibo"]),
    help="BO after the first trials: k_SE, k_phi, k_sum, BAK (the paper's), random search, or with the CNN prior",
)
@click.option("--seed", default=0, show_default=True, type=int, help="perception's and BO's random draws")
@click.option("--trials", default=None, type=click.IntRange(min=1), help="default: planner.session.trials")
@units_option
@workspace_option
@click.option("--force", is_flag=True, help="replace an existing session file")
@model_option
def session_new(
    file, mesh, cloud, depth, intrinsics, camera_pose, task, method, seed, trials, units, workspace, force, model
):
    """Perceive the scene and start a session in FILE."""
    # lazy: torch and open3d load only for a command that needs them (fast --help and completion)
    from .planner import GraspSession
    from .planner.observation import observe

    if Path(file).exists() and not force:
        raise InputError(f"{file}: a session file is already there (--force to replace it)")
    obs = observe(mesh, cloud, depth, intrinsics, camera_pose, units)
    with _locked(file):
        s = GraspSession.start(_planner(model, workspace), obs, task, method, seed, file, trials)
    click.echo(f"{file}: {task} with {method}, {s.settings.trials} trials, {len(s.pool)} candidate grasps")


def _load(file: str, model: str | None):
    """The session in ``file`` with its planner: ``--model``, else ``$BAKGRASP_MODEL``, else the model the
    session was started with (its file or MLflow URI; the digest is checked on load)."""
    # lazy: torch and open3d load only for a command that needs them (fast --help and completion)
    from .planner import GraspSession
    from .planner.planner import MODEL_ENV
    from .planner.session import session_model

    if model is None and not os.environ.get(MODEL_ENV):
        model = session_model(file)
    return GraspSession.load(file, _planner(model))


@contextlib.contextmanager
def _locked(file: str):
    """The session file's lock, held across load → ask/tell → save: a second process waits for it (then
    sees the first one's result: a second tell of one grasp is refused, never lost)."""
    # lazy: torch and open3d load only for a command that needs them (fast --help and completion)
    from .planner.session import session_lock

    lock = session_lock(Path(file))
    try:
        lock.acquire()
    except Timeout:
        raise InputError(
            f"{file}: locked by another bakgrasp process for {lock.timeout:g} s "
            f"(remove {file}.lock only if no bakgrasp process is running)"
        ) from None
    try:
        yield
    finally:
        lock.release()


@session.command("ask")
@click.argument("file", type=click.Path(exists=False, dir_okay=False))
@model_option
@json_option
def session_ask(file, model, as_json):
    """The grasp to execute next (the same until it is told)."""
    with _locked(file):
        g = _load(file, model).ask().record()
    if as_json:
        click.echo(json.dumps(g))
    else:
        click.echo(f"trial {g['trial'] + 1} ({g['kernel']}): execute this gripper pose (input frame):")
        click.echo("\n".join("  " + " ".join(f"{v:+.4f}" for v in row) for row in g["pose"]))
        click.echo(_table([g]))


@session.command("tell", context_settings={"ignore_unknown_options": True})
@click.argument("file", type=click.Path(dir_okay=False))
@click.argument("score", type=str)
@model_option
def session_tell(file, score, model):
    """The 0–4 score of the grasp last asked for (plain decimal: 0, 2.5, 4)."""
    # lazy: torch and open3d load only for a command that needs them (fast --help and completion)
    from .planner.session import parse_score

    y = parse_score(score)
    with _locked(file):
        s = _load(file, model)
        s.tell(y)
    sm = s.summary()
    click.echo(f"{file}: trial {sm['trials_told']}/{sm['trials']} scored {y:g}; best so far {sm['best']:g}")


@session.command("reject")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--reason", default="", help="why the robot could not plan it (kept in the session file)")
@click.option(
    "--count-as",
    "count_as",
    default=None,
    type=str,
    help="tell it as a trial with this 0–4 score (e.g. 0, No plan) instead of skipping it",
)
@model_option
def session_reject(file, reason, count_as, model):
    """The robot could not plan the grasp last asked for: the next ask moves to the nearest other grasp
    (a first trial: the next candidate by the same score), as the paper's protocol skips these."""
    # lazy: torch and open3d load only for a command that needs them (fast --help and completion)
    from .planner.session import parse_score

    y = None if count_as is None else parse_score(count_as)
    with _locked(file):
        s = _load(file, model)
        s.reject(reason, y)
    sm = s.summary()
    told = "not counted as a trial" if y is None else f"told as trial {sm['trials_told']} with score {y:g}"
    click.echo(f"{file}: the proposal is rejected ({told}); ask for the next grasp")


@session.command("show")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--picture", type=click.Path(dir_okay=False), help="PNG of the object with the tried grasps by score")
@model_option
@json_option
def session_show(file, picture, model, as_json):
    """The session's trials and scores."""
    with _locked(file):
        s = _load(file, model)
    sm = s.summary()
    if picture:
        # lazy: matplotlib loads only for a picture
        from .planner.figures import session_picture

        session_picture(s, Path(picture))
        sm["picture"] = str(picture)
    if as_json:
        click.echo(json.dumps(sm))
        return
    click.echo(
        f"{file}: {sm['task']} with {sm['method']} (seed {sm['seed']}), {sm['trials_told']}/{sm['trials']} "
        f"trials told, best {sm['best']}, {'success' if sm['success'] else 'no success yet'}"
        f"{'; a grasp is pending' if sm['pending'] else ''}"
    )
    for h in sm["history"]:
        click.echo(
            f"  {h['trial'] + 1:>2}  {h['kernel']:<6}  score {h['score']:g}  candidate {h['candidate']}  "
            f"roll {np.degrees(h['roll']):.0f}°  d {h['standoff']:.4g}"
        )


if __name__ == "__main__":
    main()
