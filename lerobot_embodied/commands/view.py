"""``lerobot view``: a dataset episode in Rerun (``dataset.repo_id=R dataset.root=DIR episode=N save=out.rrd``), or a
saved recording in Rerun's web viewer (``rrd=rollout.rrd web=true``); the logging is :mod:`lerobot_embodied.viz`."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lerobot_embodied.args import CliError, parse_config
from lerobot_embodied.viz import check_rrd_target, serve_web, view_dataset


@dataclass
class ViewDataset:
    """The dataset of ``lerobot view`` (``dataset.repo_id=...``, ``dataset.root=...``)."""

    # Hub-style id of the LeRobotDataset, e.g. local/fetch_push.
    repo_id: str | None = None
    # Local dataset folder (absent: the HF cache).
    root: str | None = None


@dataclass
class ViewArgs:
    """Options of ``lerobot view`` (``key=value``): a dataset episode, or a saved ``.rrd``, in Rerun."""

    dataset: ViewDataset = field(default_factory=ViewDataset)
    # Episode index of the dataset to show.
    episode: int = 0
    # Write the episode to this .rrd (no viewer needed).
    save: str | None = None
    # Open the native Rerun viewer.
    spawn: bool = False
    # A saved recording to show instead of a dataset episode (e.g. demo_out/rollout.rrd).
    rrd: str | None = None
    # Serve the recording in Rerun's web viewer (open the printed URL in a browser; Ctrl-C stops it).
    web: bool = False
    # HTTP port of the web viewer (0: a free one).
    web_port: int = 9090
    # gRPC port the web viewer reads the recording from (0: a free one).
    grpc_port: int = 9876


def main(tokens: list[str]) -> int:
    """``lerobot view dataset.repo_id=R dataset.root=DIR episode=N [save=out.rrd] [spawn=true]``, or
    ``lerobot view rrd=demo_out/rollout.rrd web=true`` (Rerun's web viewer; ``web=true`` also serves an episode)."""
    import tempfile

    args = parse_config(ViewArgs, tokens, command="view")
    if args.rrd is None and args.dataset.repo_id is None:
        raise CliError(
            "`lerobot view` needs dataset.repo_id=org/name (and dataset.root=DIR for a local dataset), "
            "or rrd=PATH.rrd for a saved recording."
        )
    if args.rrd is not None and args.dataset.repo_id is not None:
        raise CliError("Give either rrd=PATH.rrd or dataset.repo_id=..., not both.")
    if args.save is not None:
        check_rrd_target(args.save)  # before the dataset is read
    path: Path | None = Path(args.rrd) if args.rrd else None
    if path is None:
        save = args.save
        if args.web and save is None:
            save = Path(tempfile.mkdtemp(prefix="lerobot_view_")) / f"episode_{args.episode}.rrd"
        if save is None and not args.spawn:
            raise CliError(
                "Give save=PATH.rrd (no viewer needed), spawn=true (the Rerun viewer) or web=true."
            )
        path = view_dataset(args.dataset.repo_id, args.dataset.root, args.episode, save=save,
                            spawn=args.spawn and save is None)  # fmt: skip
        if path is not None and not args.web:
            print(f"Saved {path} (open with `rerun {path}`, or `lerobot view rrd={path} web=true`)")
    if args.web:
        viewer = serve_web(path, web_port=args.web_port, grpc_port=args.grpc_port)
        print(f"Rerun web viewer for {path}: {viewer.url}  (Ctrl-C stops it)", flush=True)
        try:
            viewer.process.wait()
        except KeyboardInterrupt:
            pass
        finally:
            viewer.stop()
    elif args.rrd is not None:
        import subprocess
        import sys

        if not path.is_file():
            raise CliError(f"rrd={path} is not a file.")
        if not args.spawn:
            raise CliError(
                f"rrd={path}: add web=true (Rerun's web viewer) or spawn=true (the native viewer)."
            )
        subprocess.run([sys.executable, "-m", "rerun", str(path)], check=False)
    return 0
