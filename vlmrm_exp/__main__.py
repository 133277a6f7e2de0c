"""``python -m vlmrm_exp [overrides]``: compose the config, run the selected task."""

import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

EXIT_CONFIG = 2  # a config mistake, found before any work
EXIT_RM_UNAVAILABLE_AT_START = 3  # weights or server missing: nothing was trained


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg: DictConfig):
    from vlmrm_exp.errors import ConfigError
    from vlmrm_exp.rewards import RewardModelUnavailable
    from vlmrm_exp.run import run

    try:
        return run(cfg, HydraConfig.get().runtime.output_dir)
    except ConfigError as e:
        print(f"config error: {e}", file=sys.stderr)
        sys.exit(EXIT_CONFIG)
    except RewardModelUnavailable as e:  # mid-run losses are checkpointed inside train()
        print(f"reward model unavailable: {e}", file=sys.stderr)
        sys.exit(EXIT_RM_UNAVAILABLE_AT_START)


if __name__ == "__main__":
    main()
