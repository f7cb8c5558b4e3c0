"""The image: pinned by requirements.lock, shipped models never hidden by a volume, and (where a
Docker engine runs) built and answering /health/ready."""

import re
import shutil
import subprocess
import time
import tomllib
import urllib.error
import urllib.request
import uuid
from pathlib import Path, PurePosixPath

import pytest
import yaml
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]
#: Image paths of the Dockerfile (WORKDIR, MODELS_DIR, RETRAINED_MODELS_DIR).
WORKDIR = PurePosixPath("/srv/bridgesafe")
SHIPPED_MODELS = WORKDIR / "models"
RETRAINED_MODELS = WORKDIR / "data" / "models"
#: Seconds a freshly started container may take to migrate, register and answer ready.
READY_TIMEOUT_S = 120.0


def locked_versions() -> dict[str, str]:
    """``{canonical name: version}`` of every pin in requirements.lock."""
    text = (ROOT / "requirements.lock").read_text()
    pins = re.findall(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s\\;]+)", text, flags=re.MULTILINE)
    return {canonicalize_name(name): version for name, version in pins}


def project_requirements() -> list[Requirement]:
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return [Requirement(text) for text in pyproject["project"]["dependencies"]]


def test_lock_pins_every_project_dependency_within_its_range():
    locked = locked_versions()
    for req in project_requirements():
        name = canonicalize_name(req.name)
        assert name in locked, f"{req.name} of pyproject.toml is not pinned in requirements.lock"
        assert req.specifier.contains(locked[name], prereleases=True), (
            f"requirements.lock pins {req.name}=={locked[name]}, pyproject.toml asks {req}")


def test_lock_is_hash_checked():
    blocks = re.split(r"\n(?=[A-Za-z0-9])", (ROOT / "requirements.lock").read_text())
    pins = [block for block in blocks if "==" in block.split("\n", 1)[0]]
    assert pins, "requirements.lock pins nothing"
    unhashed = [pin.split()[0] for pin in pins if "--hash=sha256:" not in pin]
    assert not unhashed, f"pins without a hash (pip refuses a partly hashed file): {unhashed}"


def test_image_installs_the_lock_and_nothing_resolved():
    dockerfile = (ROOT / "Dockerfile").read_text()
    installs = [i.strip() for i in re.findall(r"pip install ([^&\n]*)", dockerfile)]
    assert installs == ["--no-deps -r requirements.lock", "--no-deps ."], installs


def test_no_volume_hides_the_shipped_models():
    """Before: a `models` volume on /srv/bridgesafe/models kept serving the first image's
    models after an upgrade (a named volume is filled from the image only when empty)."""
    compose = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    service = compose["services"]["bridgesafe"]
    targets = [PurePosixPath(volume.split(":")[1]) for volume in service["volumes"]]
    for target in targets:
        assert not (target == SHIPPED_MODELS or target in SHIPPED_MODELS.parents), (
            f"the volume on {target} hides the image's {SHIPPED_MODELS}")
    env = service["environment"]
    assert PurePosixPath(env["MODELS_DIR"]) == SHIPPED_MODELS
    retrained = PurePosixPath(env["RETRAINED_MODELS_DIR"])
    assert retrained == RETRAINED_MODELS
    assert any(t in retrained.parents for t in targets), "retrained models persist in a volume"


def docker_engine_problem() -> str | None:
    """Why no image can be built here, or None when a Docker engine answers."""
    if shutil.which("docker") is None:
        return "no docker client on PATH"
    proc = subprocess.run(["docker", "info"], capture_output=True, text=True, timeout=30,
                          check=False)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["docker info failed"])[-1]
        return f"no Docker engine answers `docker info`: {last}"
    return None


def wait_ready(url: str, container: str) -> int:
    deadline = time.monotonic() + READY_TIMEOUT_S
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url, timeout=2) as response:
                return int(response.status)
        except urllib.error.HTTPError as exc:
            if exc.code != 503:
                return exc.code
        except (urllib.error.URLError, ConnectionError):
            pass
        time.sleep(1.0)
    logs = subprocess.run(["docker", "logs", container], capture_output=True, text=True,
                          check=False)
    pytest.fail(f"{url} not ready after {READY_TIMEOUT_S} s:\n{logs.stdout}{logs.stderr}")


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_image_builds_and_answers_ready():
    problem = docker_engine_problem()
    if problem:
        pytest.skip(problem)
    tag = f"bridgesafe-test:{uuid.uuid4().hex[:12]}"
    container = f"bridgesafe-test-{uuid.uuid4().hex[:12]}"
    subprocess.run(["docker", "build", "-t", tag, str(ROOT)], check=True, timeout=1500)
    try:
        subprocess.run(["docker", "run", "-d", "--name", container, "-p", "127.0.0.1::8000",
                        tag], check=True, capture_output=True, timeout=60)
        port = subprocess.run(["docker", "port", container, "8000/tcp"], check=True,
                              capture_output=True, text=True).stdout.split(":")[-1].strip()
        base = f"http://127.0.0.1:{port}"
        assert wait_ready(f"{base}/health/ready", container) == 200
        with urllib.request.urlopen(f"{base}/v1/bridges/paper-23m", timeout=5) as response:
            assert response.status == 200, "the shipped model's bridge is served"
    finally:
        subprocess.run(["docker", "rm", "-f", container], capture_output=True, check=False)
        subprocess.run(["docker", "rmi", "-f", tag], capture_output=True, check=False)
