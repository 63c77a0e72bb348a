"""The repository: where models/ and scenarios/ are, package versions, file hashes."""

from __future__ import annotations

import hashlib
import platform
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAPER_SCENARIOS = ("train-1", "train-2", "test-1", "test-2", "test-3")
DEFAULT_TRAINING = ("train-1", "train-2")
SCENE_XML = "transport.xml"  # the scene every world is edited from (models/)
# packages whose versions decide an episode's numbers
RESULT_PACKAGES = ("mujoco", "numpy", "scipy", "scikit-fuzzy", "deap")


def models_dir() -> Path:
    """The folder with the MJCF files and the shipped controllers (the source tree's
    models/, or a copy installed beside the package)."""
    for folder in (ROOT / "models", Path(__file__).resolve().parent / "models"):
        if (folder / SCENE_XML).exists():
            return folder
    raise FileNotFoundError(f"cannot find {SCENE_XML} in {ROOT / 'models'} or beside the "
                            "package")


def scenarios_dir() -> Path:
    """The repository's scenarios/ folder."""
    return ROOT / "scenarios"


def scenario_path(item: str) -> Path:
    """A scenario named by a file path, or by the name of a file in scenarios/ (``train-1``)."""
    p = Path(item)
    return scenarios_dir() / f"{item}.toml" if not p.suffix else p


def paper_scenarios() -> list[Path]:
    """The paper's five scenario files."""
    return [scenarios_dir() / f"{name}.toml" for name in PAPER_SCENARIOS]


def default_training() -> list[Path]:
    """The paper's training scenario files (the default of ``python -m testbed.train``)."""
    return [scenarios_dir() / f"{name}.toml" for name in DEFAULT_TRAINING]


def portable(path: Path) -> str:
    """A file as a record names it: relative to the repository's root (``scenarios/
    train-1.toml``) when it lies inside it, else absolute."""
    full = path.resolve()
    return full.relative_to(ROOT).as_posix() if full.is_relative_to(ROOT) else str(full)


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages that decide a result."""
    from importlib import metadata

    out = {"python": platform.python_version()}
    for name in ("testbed", *RESULT_PACKAGES):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def version_differences(recorded: dict[str, str], installed: dict[str, str] | None = None
                        ) -> list[str]:
    """"mujoco 4.1.0 installed, 4.0.1 recorded" for each result package that differs."""
    installed = installed or package_versions()
    return [f"{name} {installed.get(name, 'not installed')} installed, "
            f"{recorded[name]} recorded" for name in RESULT_PACKAGES
            if name in recorded and installed.get(name) != recorded[name]]


def git_commit() -> str | None:
    """The checkout's commit, with "+local changes" where tracked files differ from it (None
    outside a git checkout, or without git)."""
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.CalledProcessError):
        return None
    return commit + ("+local changes" if dirty else "")


def numpy_avx512() -> bool:
    """Whether NumPy runs its AVX-512 kernels in this process (False where the CPU lacks them
    or NPY_DISABLE_CPU_FEATURES=X86_V4 switches them off)."""
    from numpy._core._multiarray_umath import __cpu_features__

    return bool(__cpu_features__.get("AVX512_SKX"))


def simd_words() -> str:
    """"AVX-512" where NumPy runs its AVX-512 kernels (`numpy_avx512`), else "no AVX-512".
    The two give other last bits, which long re-planning episodes amplify into other ends on
    some maps."""
    return "AVX-512" if numpy_avx512() else "no AVX-512"


def cpu_model() -> str:
    """The CPU's model name, the cores this process sees and NumPy's kernels (`simd_words`),
    e.g. "AMD EPYC 7B13, 2 vCPUs, no AVX-512" (the name from /proc/cpuinfo on Linux, else the
    platform's processor string)."""
    import os

    name = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                name = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    count = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{name}, {count} vCPUs, {simd_words()}"
