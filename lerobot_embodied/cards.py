"""Model cards written offline with LeRobot's own template and card fields (no Hub validation call)."""

from __future__ import annotations

import json
from importlib.resources import files
from pathlib import Path


def _eval_section(eval_info: dict) -> str:
    """Markdown table of per-task success rates with 95% Wilson and Clopper-Pearson intervals."""
    from lerobot_embodied_eval.intervals import proportion_ci

    lines = [
        "## Evaluation",
        "",
        "| task | successes | rate | 95% Wilson | 95% Clopper-Pearson |",
        "|---|---|---|---|---|",
    ]
    for i, task in enumerate(eval_info.get("per_task", [])):
        successes = [bool(s) for s in task.get("metrics", {}).get("successes", [])]
        if not successes:
            continue
        k, n = sum(successes), len(successes)
        w = proportion_ci(k, n, method="wilson")
        cp = proportion_ci(k, n, method="clopper_pearson")
        name = task.get("task") or task.get("task_group") or f"task {i}"
        lines.append(
            f"| {name} | {k}/{n} | {k / n:.3f} | [{w.low:.3f}, {w.high:.3f}] | [{cp.low:.3f}, {cp.high:.3f}] |"
        )
    return "\n".join(lines) + "\n"


def _card_config(path: Path):
    """``config.json``'s ``type`` and features as the card template reads them (``feature.type.value``,
    ``feature.shape``). Raises ValueError naming the file when it has no policy ``type``."""
    from types import SimpleNamespace

    raw = json.loads(path.read_text())
    if not isinstance(raw, dict) or not isinstance(raw.get("type"), str):
        raise ValueError(
            f"{path} has no policy `type`: push a `pretrained_model` folder written by lerobot-train."
        )

    def features(key: str) -> dict:
        return {name: SimpleNamespace(type=SimpleNamespace(value=f["type"]), shape=tuple(f["shape"]))
                for name, f in (raw.get(key) or {}).items()}  # fmt: skip

    return SimpleNamespace(type=raw["type"], input_features=features("input_features"),
                           output_features=features("output_features"))  # fmt: skip


def _dataset_meta(root: Path) -> dict:
    """What the card states of a LeRobot v3 dataset at ``root``, read from ``meta/info.json`` and
    ``meta/tasks.parquet`` (the fields ``LeRobotDatasetMetadata`` gives; importing LeRobot's dataset stack for them
    costs a push ~10 CPU-s)."""
    import pyarrow.parquet as pq

    info = json.loads((root / "meta" / "info.json").read_text())
    tasks = pq.read_table(root / "meta" / "tasks.parquet", columns=["task"]).column("task").to_pylist()
    return {
        "episodes": info["total_episodes"],
        "frames": info["total_frames"],
        "fps": info["fps"],
        "tasks": [str(t) for t in tasks],
        "robot_type": info.get("robot_type"),
        "camera_keys": [k for k, f in info["features"].items() if f.get("dtype") in ("video", "image")],
    }


def policy_card(model_dir: Path, repo_id: str, eval_info: dict | None = None) -> str:
    """README.md for a pushed policy: LeRobot's card fields and template, plus evaluation intervals when known.

    Args:
        model_dir: a ``pretrained_model`` folder (config.json, model.safetensors, optional train_config.json).
        repo_id: the repo it is pushed to.
        eval_info: the content of lerobot-eval's ``eval_info.json``, if any.
    """
    from huggingface_hub import ModelCard, ModelCardData
    from lerobot import __version__

    # config.json read as JSON: the card needs its type and features only, and parsing it with LeRobot's
    # PreTrainedConfig imports LeRobot's config stack and every plugin (transformers included): ~13 CPU-s of a
    # push's 14 (2026-12-22, issue 32).
    cfg = _card_config(model_dir / "config.json")
    train = {}
    if (model_dir / "train_config.json").is_file():
        train = json.loads((model_dir / "train_config.json").read_text())
    dataset_cfg = train.get("dataset") or {}
    dataset_repo_id = dataset_cfg.get("repo_id")
    context: dict = {
        "training": None,
        "input_features": cfg.input_features or {},
        "output_features": cfg.output_features or {},
        "dataset": None,
        "robot_type": None,
        "cameras": [],
        "policy_repo_id": repo_id,
        "base_model": None,
    }
    if train:
        optimizer = train.get("optimizer") or {}
        context["training"] = {
            "steps": train.get("steps"),
            "batch_size": train.get("batch_size"),
            "seed": train.get("seed"),
            "optimizer": optimizer.get("type"),
            "lr": optimizer.get("lr"),
            "lerobot_version": __version__,
        }
    if dataset_repo_id and dataset_cfg.get("root"):
        try:
            meta = _dataset_meta(Path(dataset_cfg["root"]))
            context["dataset"] = {
                "repo_id": dataset_repo_id,
                **{k: meta[k] for k in ("episodes", "frames", "fps", "tasks")},
            }
            context["robot_type"] = meta["robot_type"]
            context["cameras"] = [key.split(".")[-1] for key in meta["camera_keys"]]
        except Exception:  # the dataset folder may be gone; the card then omits its statistics
            context["dataset"] = None
    card_data = ModelCardData(
        license="apache-2.0",
        library_name="lerobot",
        pipeline_tag="robotics",
        tags=sorted({"robotics", "lerobot", "lerobot-embodied", cfg.type}),
        model_name=cfg.type,
        datasets=dataset_repo_id,
    )
    template = (
        files("lerobot.templates").joinpath("lerobot_modelcard_template.md").read_text(encoding="utf-8")
    )
    card = ModelCard.from_template(card_data, template_str=template, **context)
    text = str(card)
    if eval_info:
        text = text.rstrip() + "\n\n" + _eval_section(eval_info)
    return text
