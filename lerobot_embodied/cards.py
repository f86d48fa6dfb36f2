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


def policy_card(model_dir: Path, repo_id: str, eval_info: dict | None = None) -> str:
    """README.md for a pushed policy: LeRobot's card fields and template, plus evaluation intervals when known.

    Args:
        model_dir: a ``pretrained_model`` folder (config.json, model.safetensors, optional train_config.json).
        repo_id: the repo it is pushed to.
        eval_info: the content of lerobot-eval's ``eval_info.json``, if any.
    """
    from huggingface_hub import ModelCard, ModelCardData
    from lerobot import __version__
    from lerobot.configs.policies import PreTrainedConfig

    from lerobot_embodied.plugins import register_plugins

    register_plugins()  # the policy type may be a plugin's
    cfg = PreTrainedConfig.from_pretrained(model_dir)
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
            from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

            meta = LeRobotDatasetMetadata(dataset_repo_id, root=dataset_cfg["root"])
            context["dataset"] = {
                "repo_id": dataset_repo_id,
                "episodes": meta.total_episodes,
                "frames": meta.total_frames,
                "fps": meta.fps,
                "tasks": [str(t) for t in meta.tasks.index],
            }
            context["robot_type"] = meta.robot_type
            context["cameras"] = [key.split(".")[-1] for key in meta.camera_keys]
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
