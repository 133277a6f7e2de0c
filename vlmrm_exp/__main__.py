"""``python -m vlmrm_exp [overrides]``: compose the config, run the selected task."""

import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg: DictConfig):
    from vlmrm_exp.config import ConfigError
    from vlmrm_exp.run import run

    try:
        return run(cfg, HydraConfig.get().runtime.output_dir)
    except ConfigError as e:
        print(f"config error: {e}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
