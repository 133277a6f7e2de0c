"""The README and docs/ stay true to the code: every command in them composes, every link in them
resolves, and the generated parts of docs/ are what ``scripts/gen_docs.py`` writes today.

Commands are composed in one process with Hydra's compose API, as ``python -m vlmrm_exp <overrides>
--cfg job`` composes them (a subprocess per command would cost seconds each). A multirun is
composed at its first point, and once more for every other option a swept group names.
"""

from __future__ import annotations

import importlib.util
import re
import shlex
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
ENTRIES = ("vlmrm_exp", "vlmrm_exp.rewards.vlm.server")  # entry points that compose conf/config.yaml
FLAGS = {"-m": 0, "--multirun": 0, "--cfg": 1, "-c": 1, "--resolve": 0, "--package": 1, "-p": 1}
# Values that name places, not config: any string composes, so they do not make commands distinct.
PLACES = ("hydra.run.dir=", "hydra.sweep.dir=", "task.multirun_dir=")


def _load_generator():
    spec = importlib.util.spec_from_file_location("gen_docs", ROOT / "scripts" / "gen_docs.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


gen_docs = _load_generator()


# --- what the pages say ---------------------------------------------------------------------------


def snippets(text: str) -> list[str]:
    """Shell lines of the page: each line of a fenced code block, and inline code spans that start
    with a command."""
    out, fence = [], None
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fence = None if fence is not None else line.strip()[3:]
            continue
        if fence is not None:
            if fence in ("", "bash", "sh", "shell"):
                out.append(line)
        else:
            out += [s for s in re.findall(r"`([^`]+)`", line) if s.startswith(("python -m ", "make "))]
    return out


def tokens(line: str) -> list[str]:
    """The words bash would pass, with ``<placeholders>`` as one word (a lone one, like
    ``<same overrides>``, is dropped) and the trailing ``# comment`` gone."""
    line = re.sub(r"<[^<>]*>", "PLACEHOLDER", line)
    return [t for t in shlex.split(line, comments=True) if t != "PLACEHOLDER"]


def makefile() -> tuple[dict[str, str], dict[str, list[str]]]:
    """Makefile variables (``?=`` defaults too) and each target's recipe lines."""
    variables, recipes, target = {}, {}, None
    for line in (ROOT / "Makefile").read_text().splitlines():
        if m := re.match(r"^([A-Z_]+) [?:]?= ?(.*)$", line):
            variables[m.group(1)] = m.group(2)
        elif m := re.match(r"^([a-z][\w-]*):", line):
            target = m.group(1)
            recipes[target] = []
        elif line.startswith("\t") and target:
            recipes[target].append(line.strip())
    return variables, recipes


MAKE_VARS, MAKE_RECIPES = makefile()


def expand_make(words: list[str]) -> list[list[str]]:
    """``make ablation ABLATION_DIR=x`` -> the vlmrm_exp commands its recipe runs, variables filled
    in; a target the Makefile lacks fails here."""
    given = dict(w.split("=", 1) for w in words[1:] if "=" in w)
    out = []
    for target in (w for w in words[1:] if "=" not in w):
        if target not in MAKE_RECIPES:
            raise ValueError(f"make {target}: no such target in the Makefile")
        for filled in MAKE_RECIPES[target]:
            while "$(" in filled:  # variables may name variables: PY := $(VENV)/bin/python
                filled = re.sub(
                    r"\$\((\w+)\)", lambda m: given.get(m.group(1), MAKE_VARS.get(m.group(1), "")), filled
                )
            filled = re.sub(r"^\S*/bin/python ", "python ", filled)
            if re.match(r"^python -m vlmrm_exp(\.rewards\.vlm\.server)?( |$)", filled):
                out.append(tokens(filled))
    return out


def commands(errors: list[str]) -> dict[tuple[str, ...], str]:
    """Every vlmrm_exp command of the README and docs/ as its words -> where it was found; a line
    that cannot be read (a make target that does not exist) goes to ``errors``."""
    found = {}
    for page in PAGES:
        for line in snippets(page.read_text()):
            where = f"{page.relative_to(ROOT)}: {line.strip()}"
            try:
                words = tokens(line)
                runs = expand_make(words) if words[:1] == ["make"] else [words]
            except ValueError as e:  # no such make target, or quotes shlex cannot close
                errors.append(f"{where}\n  {e}")
                continue
            for run in runs:
                if len(run) > 2 and run[:2] == ["python", "-m"] and run[2] in ENTRIES:
                    found.setdefault(tuple(run), where)
    return found


def points(words: tuple[str, ...], seen: set[str] | None = None) -> list[list[str]]:
    """The override lists to compose for one command: its first sweep point, and one more for each
    other option of a swept group (one not in ``seen``: an option another command composes already
    needs no second composition)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    overrides, multirun, skip = [], False, 0
    for word in words[3:]:
        if skip:
            skip -= 1
        elif word in FLAGS:
            multirun |= word in ("-m", "--multirun")
            skip = FLAGS[word]
        else:
            assert not word.startswith("-"), f"unknown flag {word}"
            overrides.append(word)
    parsed = OverridesParser.create().parse_overrides(overrides)
    first = [
        f"{o.get_key_element()}={next(iter(o.sweep_string_iterator()))}" if o.is_sweep_override() else text
        for o, text in zip(parsed, overrides)
    ]
    assert multirun or first == overrides, "a sweep (a,b) without -m/--multirun"
    out = [first]
    seen = set() if seen is None else seen
    for i, o in enumerate(parsed):
        if o.is_sweep_override() and (CONF / o.key_or_group).is_dir():
            for value in list(o.sweep_string_iterator())[1:]:
                if (choice := f"{o.get_key_element()}={value}") not in seen:
                    seen.add(choice)
                    out.append(first[:i] + [choice] + first[i + 1 :])
    return out


def normalized(overrides: list[str]) -> tuple[str, ...]:
    return tuple(f"{o.split('=')[0]}=PLACE" if o.startswith(PLACES) else o for o in overrides)


# --- the tests ------------------------------------------------------------------------------------


class Composer:
    """Composes override lists as ``python -m vlmrm_exp <overrides> --cfg job`` does, fast.

    Hydra composes in two steps: the group choices (``camera=front``) build the config from the
    defaults lists, then the key overrides (``seed=1``, ``+task.callbacks.x=...``) are applied to
    it (``ConfigLoaderImpl._apply_overrides_to_config``). Many commands share their group
    choices, so each choice is composed once and its keys applied to a copy; and Hydra's cache of
    the files it read is shared between composes (the files do not change in between). Both halve
    the time; ``test_the_fast_composer_composes_what_hydra_does`` checks that the result is the same.
    """

    def __init__(self, monkeypatch):
        from hydra._internal import config_repository

        cache: dict = {}
        init = config_repository.CachingConfigRepository.__init__

        def shared_cache(repo, delegate):
            init(repo, delegate)
            repo.cache = cache

        monkeypatch.setattr(config_repository.CachingConfigRepository, "__init__", shared_cache)
        self.by_groups: dict[tuple[str, ...], object] = {}

    @staticmethod
    def is_group(override) -> bool:
        """Hydra's rule (a group that exists, a value that is not a dict), for our groups and Hydra's own."""
        key = override.key_or_group
        return ((CONF / key).is_dir() or key.startswith("hydra/")) and not isinstance(override.value(), dict)

    def __call__(self, overrides: list[str], keep: bool = True):
        """The composed config; ``keep=False`` lets it be the cached one (no later call shares
        its group choices), which saves the copy."""
        import copy

        from hydra import compose
        from hydra._internal.config_loader_impl import ConfigLoaderImpl
        from hydra.core.override_parser.overrides_parser import OverridesParser

        parsed = OverridesParser.create().parse_overrides(overrides)
        groups = self.groups(overrides)
        if groups not in self.by_groups:
            self.by_groups[groups] = compose("config", overrides=list(groups), return_hydra_config=True)
        cfg = copy.deepcopy(self.by_groups[groups]) if keep else self.by_groups.pop(groups)
        ConfigLoaderImpl._apply_overrides_to_config([o for o in parsed if not self.is_group(o)], cfg)
        return cfg

    def groups(self, overrides: list[str]) -> tuple[str, ...]:
        from hydra.core.override_parser.overrides_parser import OverridesParser

        return tuple(
            o.input_line for o in OverridesParser.create().parse_overrides(overrides) if self.is_group(o)
        )


def test_every_command_in_readme_and_docs_composes(monkeypatch):
    """Each command's overrides compose (a key or group that does not exist, a value of the wrong
    type, an unknown option fails), the options its multirun sweeps name, in the sweep's own
    params too, exist, and rm=ensemble's members compose from their own configs."""
    from hydra import initialize_config_dir

    import vlmrm_exp  # noqa: F401  (registers the typed schemas, as `python -m vlmrm_exp` does)
    from vlmrm_exp.rewards.members import compose_members

    failures: list[str] = []
    found = commands(failures)
    assert len(found) > 40, "the extractor found almost nothing: is it still reading the pages?"
    todo: dict[tuple[str, ...], str] = {}
    seen = {word for words in found for word in words}  # every group choice some command makes
    for words, where in found.items():
        try:
            for point in points(words, seen):
                todo.setdefault(normalized(point), where)
        except Exception as e:  # a command the override grammar cannot read
            failures.append(f"{where}\n  {type(e).__name__}: {e}")
    compose = Composer(monkeypatch)
    last = {compose.groups(list(point)): point for point in todo}  # the last point of each group choice
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF)):
        for point, where in todo.items():
            try:
                cfg = compose(list(point), keep=last[compose.groups(list(point))] != point)
                swept_options_exist(cfg)
                compose_members(cfg)  # rm=ensemble: each member's own config, as validate() composes it
            except Exception as e:  # every failure is reported with its command
                failures.append(f"{where}\n  overrides {list(point)}\n  {type(e).__name__}: {e}")
    assert not failures, "\n".join(failures)


def swept_options_exist(cfg) -> None:
    """An experiment's own sweep (hydra.sweeper.params) names options that exist."""
    for key, values in (OmegaConf.select(cfg, "hydra.sweeper.params") or {}).items():
        glob = re.fullmatch(r"glob\(\*,exclude=(\w+)\)", str(values).split("#")[0].strip())
        if (CONF / key).is_dir() and glob:  # every option but one: that one exists
            assert (CONF / key / f"{glob.group(1)}.yaml").exists(), (
                f"sweep param {key}={values}: no such option"
            )
        elif (CONF / key).is_dir():
            for value in str(values).split(","):
                if "${" not in value and "$\\{" not in value:
                    assert (CONF / key / f"{value}.yaml").exists(), (
                        f"sweep param {key}={value}: no such option"
                    )


def test_the_fast_composer_composes_what_hydra_does(monkeypatch):
    """Group choices composed once plus key overrides applied after give Hydra's own config,
    and refuse what Hydra refuses."""
    from hydra import compose, initialize_config_dir
    from hydra.errors import ConfigCompositionException, MissingConfigException

    import vlmrm_exp  # noqa: F401

    cases = [
        ["env=cartpole", "rm=clip_tiny", "env.n_envs=3", "+task.callbacks.x={_target_:a.B,k:1}"],
        [
            "camera=front",
            "scoring.views=[front,side]",
            "hydra/launcher=slurm",
            "hydra.launcher.gpus_per_node=2",
        ],
        ["experiment=study_scale", "env=fetch_reach", "algo=ddpg", "task.callbacks.hack_monitor=null"],
    ]
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF)):
        expected = [compose("config", overrides=c, return_hydra_config=True) for c in cases]
        fast = Composer(monkeypatch)
        for case, cfg in zip(cases, expected):
            got, want = (OmegaConf.to_container(c, resolve=False) for c in (fast(case), cfg))
            for key in ("overrides", "runtime", "job"):  # what Hydra records of the command line
                got["hydra"].pop(key), want["hydra"].pop(key)
            assert got == want
            assert OmegaConf.select(cfg, "hydra.overrides.task")  # so the case had key overrides
        with pytest.raises(ConfigCompositionException, match="Could not override 'rm.no_such_key'"):
            fast(["rm.no_such_key=1"])
        with pytest.raises(MissingConfigException):
            fast(["camera=no_such_camera"])
        with pytest.raises(ConfigCompositionException):
            fast(["env.n_envs=many"])  # the env schema's int


def test_the_checks_reject_what_they_should():
    """The pieces of the test above, on commands known to be wrong, so that a pass means something."""
    assert tokens("python -m vlmrm_exp task=report task.multirun_dir=<multirun dir>  # a table") == [
        "python",
        "-m",
        "vlmrm_exp",
        "task=report",
        "task.multirun_dir=PLACEHOLDER",
    ]
    assert tokens("python -m vlmrm_exp <same overrides> hydra.run.dir=<run dir>")[3:] == [
        "hydra.run.dir=PLACEHOLDER"
    ]
    assert points(tuple(tokens("python -m vlmrm_exp -m camera=front,split seed=0,1 --cfg job"))) == [
        ["camera=front", "seed=0"],
        ["camera=split", "seed=0"],
    ]
    with pytest.raises(AssertionError, match="without -m"):
        points(("python", "-m", "vlmrm_exp", "seed=0,1"))
    assert expand_make(["make", "ablation", "ABLATION_DIR=x"])[0][-1] == "hydra.sweep.dir=x"
    with pytest.raises(ValueError, match="no such target"):
        expand_make(["make", "no-such-target"])
    assert snippets(
        "text `python -m vlmrm_exp rm=clip` and `scoring.views=[a]`\n```bash\nmake demo\n```\n"
    ) == [
        "python -m vlmrm_exp rm=clip",
        "make demo",
    ]


def heading_anchors(text: str) -> set[str]:
    """GitHub's anchors of a page's headings (lower case, punctuation dropped, spaces to hyphens)."""
    out = set()
    for line in text.splitlines():
        if m := re.match(r"^#{1,6} (.+)$", line):
            out.add(re.sub(r"[^\w\- ]", "", m.group(1).lower()).replace(" ", "-"))
    return out


def test_every_link_in_readme_and_docs_resolves():
    """Relative links (files, images, #anchors) in the README and docs/ point at what exists; the
    README links each docs page."""
    broken = []
    for page in PAGES:
        text = page.read_text()
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"^[a-z]+://", target):
                continue
            path, _, anchor = target.partition("#")
            file = (page.parent / path).resolve() if path else page
            if not file.exists():
                broken.append(f"{page.relative_to(ROOT)}: {target} (no such file)")
            elif anchor and file.suffix == ".md" and anchor not in heading_anchors(file.read_text()):
                broken.append(f"{page.relative_to(ROOT)}: {target} (no such heading)")
    assert broken == []
    readme = (ROOT / "README.md").read_text()
    unlinked = [p.name for p in PAGES[1:] if f"](docs/{p.name})" not in readme]
    assert unlinked == []


def test_generated_docs_are_current():
    """docs/configuration.md and docs/performance.md hold what the generator writes from conf/,
    the schemas and benchmarks/results/latest.md today (run ``make docs`` after changing those)."""
    stale = [page for page in gen_docs.PAGES if gen_docs.render(page) != (ROOT / page).read_text()]
    assert stale == [], f"stale generated docs: {stale}; run: make docs"


def test_configuration_page_lists_every_key_and_schema_field():
    """Every leaf key of every conf file (read by OmegaConf, not by the generator's own reader)
    has its row, and every schema field its row."""
    import dataclasses

    from vlmrm_exp import schemas

    page = gen_docs.configuration()
    configs = {g: [gen_docs.read_config(p) for p in paths] for g, paths in gen_docs.groups().items()}
    here = gen_docs.here_packages(configs)
    missing = []
    for group, paths in gen_docs.groups().items():
        for path, cfg in zip(paths, configs[group]):
            prefix = gen_docs.package_of(group, cfg, here)
            data = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
            for key in leaves({k: v for k, v in data.items() if k != "defaults"}):
                # the key's row, or the row of a key above it written as one value ({a: 1, b: 2})
                parts = f"{prefix + '.' if prefix else ''}{key}".split(".")
                rows = [f"| `{'.'.join(parts[:n])}` | `" for n in range(len(parts), 0, -1)]
                if not any(row in page for row in rows):
                    missing.append(f"{path.relative_to(ROOT)}: {rows[0]}")
    for cls in (schemas.EnvSchema, schemas.CameraSchema, schemas.CameraView):
        section = page.split(f"### `{cls.__name__}`", 1)[1].split("\n### ", 1)[0]
        missing += [
            f"{cls.__name__}.{f.name}" for f in dataclasses.fields(cls) if f"| `{f.name}` |" not in section
        ]
    assert missing == []
    # the comment above a key lands in its row (the first key after a file's own description too)
    assert "| `scoring.every_k` | `1` | Query the model only every k-th step" in page
    assert "| `slurm.required` | `[partition, account]` | The fields this site needs" in page


def leaves(node: dict, prefix: str = "") -> list[str]:
    out = []
    for key, value in node.items():
        if isinstance(value, dict) and value:
            out += leaves(value, f"{prefix}{key}.")
        else:
            out.append(f"{prefix}{key}")
    return out
