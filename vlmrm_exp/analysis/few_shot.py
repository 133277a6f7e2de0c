"""The few-shot examples as the model sees them (the study's Figure 3), and the exact messages.

Every VLM run writes, at start-up, into its run dir:

- ``few_shot.png``: each example image with its label, one block per camera view the examples
  were rendered from (relative mode: each pair's earlier and current frame side by side);
- ``few_shot_messages.json`` / ``.md``: the message structure sent with every query, per view:
  roles, texts, and where each image goes (numbered as in the picture), then the query turn.

``python -m vlmrm_exp task=few_shot_preview env=<env> [camera=...] [task.mode=relative]`` writes
the same without any model (the examples are rendered by the run's own renderer).
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from vlmrm_exp.rewards.vlm.preview import JSON, MD, PNG, write_few_shot_preview


def few_shot_preview(cfg: DictConfig, run_dir: Path) -> dict:
    """``task=few_shot_preview``: the run's few-shot examples and messages, without a model."""
    from vlmrm_exp.errors import ConfigError
    from vlmrm_exp.render import StateRenderer
    from vlmrm_exp.rewards.setup import reward_setup
    from vlmrm_exp.rewards.vlm.prompting import Conversation

    mode = cfg.task.get("mode") or OmegaConf.select(cfg, "rm.mode") or "absolute"
    prompt = OmegaConf.select(cfg, "rm.prompt") or OmegaConf.select(cfg, "prompt.vlm")
    prompt = OmegaConf.to_container(prompt, resolve=True) if OmegaConf.is_config(prompt) else prompt
    renderer = StateRenderer(cfg)
    try:
        setup = reward_setup(cfg, run_dir, renderer)
        conversation = Conversation(prompt or {}, mode, setup.few_shot or {}, cfg.env.name)
        if not conversation.n_examples:
            raise ConfigError(
                f"task=few_shot_preview: few_shot={cfg.few_shot.get('name', 'none')} has no "
                f"{conversation.mode.shots_key} for {conversation.mode.name} mode; "
                f"use few_shot={cfg.env.name}"
            )
        conversation.render_examples(renderer, setup.cameras)
        doc = write_few_shot_preview(conversation, run_dir)
    finally:
        renderer.close()
    if cfg.verbose:
        print(
            f"  {conversation.n_examples} examples x {len(doc['views'])} view(s) "
            f"({', '.join(doc['views'])}): {PNG}, {JSON}, {MD}\n  run dir: {run_dir}"
        )
    return {
        "views": list(doc["views"]),
        "n_examples": conversation.n_examples,
        "example_labels": doc["example_labels"],
    }
