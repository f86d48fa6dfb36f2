"""LeRobot v0.6.1's own policy contract, for every policy type this repository ships (``policies/*``).

Two tiers:

* ``test_lerobot_policy_contract_file_passes_for_our_types`` runs LeRobot's ``tests/policies/test_policies.py``
  itself (``test_get_policy_and_config_classes``, ``test_policy_defaults``, ``test_save_and_load_pretrained``),
  parametrized with our types, in a subprocess. The file is not vendored: it comes from a LeRobot v0.6.1 source
  tree named by ``LEROBOT_SOURCE`` (a checkout of the ``v0.6.1`` tag; ``git clone --depth 1 -b v0.6.1
  https://github.com/huggingface/lerobot``), copied at test time into ``tmp_path``. LeRobot's sdist on PyPI does
  not carry ``tests/policies`` (checked 2026-12-16: ``lerobot-0.6.1.tar.gz`` holds six top-level test files only)
  and these machines cannot reach GitHub, so without ``LEROBOT_SOURCE`` it skips with that reason; a
  ``LEROBOT_SOURCE`` that lacks the file or is another version fails.
* The ``test_contract_*`` tests are the same three checks written here, on the same features as LeRobot's
  fixture (one 84x84 camera, 6-D state, 6-D action), so the contract is held in every run.
"""

import importlib
import inspect
import os
import re
import shutil
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import lerobot
import pytest
import torch
from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.factory import get_policy_class, make_policy_config
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE

REPO = Path(__file__).resolve().parents[1]
LEROBOT_TESTS = (
    "test_get_policy_and_config_classes",
    "test_policy_defaults",
    "test_save_and_load_pretrained",
)


def our_policy_types() -> list[str]:
    """Every policy type registered by a ``policies/<name>/lerobot_policy_<name>`` package of this repository."""
    packages = sorted(p.parent.name for p in REPO.glob("policies/*/lerobot_policy_*/__init__.py"))
    for name in packages:
        importlib.import_module(name)  # registers its config type(s)
    return sorted(
        t
        for t, cls in PreTrainedConfig.get_known_choices().items()
        if cls.__module__.split(".")[0] in packages
    )


OUR_TYPES = our_policy_types()


def test_our_types_are_found():
    assert {"rh_diffusion", "tok_vla", "dagger"} <= set(OUR_TYPES)


# -- LeRobot's own file -----------------------------------------------------------------------------------

_CONFTEST = '''"""Written by lerobot-embodied's test: register the installed plugins before LeRobot's tests collect."""
import torch
from lerobot.configs.policies import PreTrainedConfig
from lerobot.utils.import_utils import register_third_party_plugins

torch.set_num_threads(1)
register_third_party_plugins()
_missing = sorted(set({types!r}) - set(PreTrainedConfig.get_known_choices()))
if _missing:
    raise RuntimeError(f"plugin policy types not registered after register_third_party_plugins(): {{_missing}}")
'''


def lerobot_source() -> Path:
    """The LeRobot v0.6.1 source tree named by ``LEROBOT_SOURCE`` (skips when unset, fails when unusable)."""
    env = os.environ.get("LEROBOT_SOURCE")
    if not env:
        pytest.skip(
            "LeRobot's tests/policies/test_policies.py is not in its PyPI sdist and GitHub is unreachable here: "
            "set LEROBOT_SOURCE to a LeRobot v0.6.1 checkout to run it (the test_contract_* tests below hold "
            "the same checks)"
        )
    root = Path(env)
    target = root / "tests" / "policies" / "test_policies.py"
    if not target.is_file():
        pytest.fail(
            f"LEROBOT_SOURCE={env} has no tests/policies/test_policies.py; point it at a LeRobot checkout."
        )
    pyproject = root / "pyproject.toml"
    if pyproject.is_file():
        version = tomllib.loads(pyproject.read_text())["project"]["version"]
        if version != lerobot.__version__:
            pytest.fail(
                f"LEROBOT_SOURCE={env} is LeRobot {version}, the installed one is {lerobot.__version__}; "
                f"check out tag v{lerobot.__version__}."
            )
    return root


def test_lerobot_policy_contract_file_passes_for_our_types(tmp_path):
    root = lerobot_source()
    work = tmp_path / "lerobot_tests"
    shutil.copytree(root / "tests", work / "tests", ignore=shutil.ignore_patterns("__pycache__"))
    target = work / "tests" / "policies" / "test_policies.py"
    text, n = re.subn(
        r"^_ALL_POLICIES = \[.*\]$", f"_ALL_POLICIES = {OUR_TYPES!r}", target.read_text(), flags=re.M
    )
    assert n == 1, "LeRobot's test_policies.py no longer has one `_ALL_POLICIES = [...]` line to parametrize"
    target.write_text(text)
    (work / "conftest.py").write_text(_CONFTEST.format(types=OUR_TYPES))
    (work / "pytest.ini").write_text(
        "[pytest]\naddopts =\n"
    )  # LeRobot's rootdir, not this repository's config
    report = tmp_path / "report.xml"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1", "HF_HOME": str(tmp_path / "hf_home")}
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "tests/policies/test_policies.py", "-q", "-p", "no:cacheprovider",
         "-k", " or ".join(LEROBOT_TESTS), f"--junitxml={report}"],
        cwd=work, env=env, capture_output=True, text=True, timeout=540,
    )  # fmt: skip
    tail = (proc.stdout + proc.stderr)[-6000:]
    assert report.is_file(), f"LeRobot's tests did not run:\n{tail}"
    outcomes = {}
    for case in ET.parse(report).getroot().iter("testcase"):
        bad = [c.tag for c in case if c.tag in ("failure", "error", "skipped")]
        outcomes[case.get("name")] = bad[0] if bad else "passed"
    expected = {f"{test}[{t}]" for test in LEROBOT_TESTS for t in OUR_TYPES}
    assert set(outcomes) == expected, f"ran {sorted(outcomes)}, expected {sorted(expected)}\n{tail}"
    failed = {k: v for k, v in outcomes.items() if v != "passed"}
    assert not failed and proc.returncode == 0, f"not passed: {failed}\n{tail}"


# -- The same checks, held here -----------------------------------------------------------------------------

A, DS, SIDE = (
    6,
    6,
    84,
)  # LeRobot's fixture: action (6,), state (6,), one camera 84x84 (CHW as policy features)


def _default_config_with_features(policy_type: str) -> PreTrainedConfig:
    cfg = make_policy_config(policy_type)  # no arguments, as LeRobot's tests call it
    cfg.output_features = {ACTION: PolicyFeature(FeatureType.ACTION, (A,))}
    cfg.input_features = {
        f"{OBS_IMAGES}.laptop": PolicyFeature(FeatureType.VISUAL, (3, SIDE, SIDE)),
        OBS_STATE: PolicyFeature(FeatureType.STATE, (DS,)),
    }
    return cfg


@pytest.mark.parametrize("policy_type", OUR_TYPES)
def test_contract_policy_class_names_its_type_and_takes_its_config_class(policy_type):
    cls = get_policy_class(policy_type)
    cfg = make_policy_config(policy_type)
    assert cls.name == policy_type
    annotation = inspect.signature(cls.__init__).parameters["config"].annotation
    assert isinstance(annotation, type), (
        f"{cls.__name__}.__init__'s config annotation is {annotation!r}, not a class"
    )
    assert issubclass(type(cfg), annotation)


@pytest.mark.parametrize("policy_type", OUR_TYPES)
def test_contract_defaults_build_and_save_load_is_bit_identical(policy_type, tmp_path):
    torch.manual_seed(0)  # weight init only; the check is exact equality after the round trip
    cls = get_policy_class(policy_type)
    cfg = _default_config_with_features(policy_type)
    policy = cls(cfg)
    policy.to(cfg.device)
    policy.save_pretrained(tmp_path / "saved")
    loaded = cls.from_pretrained(tmp_path / "saved", config=cfg)
    params, params_loaded = list(policy.parameters()), list(loaded.parameters())
    assert len(params) == len(params_loaded) > 0
    torch.testing.assert_close(params, params_loaded, rtol=0, atol=0)
