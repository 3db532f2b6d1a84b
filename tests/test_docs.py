"""The documentation site: it builds with `mkdocs build --strict` (no broken link, no
warning), every public name of every tier has an entry, every run file dataset is on the
run-file page, and every code block of the pages runs as a reader would run it.

A code block runs in a fresh folder per page, in a fresh interpreter (python blocks of a
page run one after another in one process, as a reader pastes them; bash blocks through
bash with `pdfrac` on the PATH; toml blocks must be whole scenes that build). A block
whose first line is `# slow: ...` runs under `pytest -m slow` only; one whose first line is
`# ci: ...` is what `.ci/run` itself runs on a clean clone (install commands).
"""

import os
import pathlib
import re
import subprocess
import sys
import zlib

import pytest

import pdfrac_jax as pf

ROOT = pathlib.Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```", re.M | re.S)
TIERS = (
    "pdfrac_jax",
    "pdfrac_jax.scene",
    "pdfrac_jax.physics",
    "pdfrac_jax.calibrate",
    "pdfrac_jax.analysis",
    "pdfrac_jax.nondim",
    "pdfrac_jax.study",
    "pdfrac_jax.bench",
)


def _blocks():
    """(page, index, language, code) of every fenced block of every page."""
    out = []
    for page in sorted(DOCS.rglob("*.md")):
        for i, match in enumerate(FENCE.finditer(page.read_text())):
            out.append((page.relative_to(DOCS).as_posix(), i, match.group(1), match.group(2)))
    return out


BLOCKS = _blocks()


def _kind(code: str) -> str:
    first = code.lstrip().splitlines()[0] if code.strip() else ""
    return "slow" if first.startswith("# slow:") else "ci" if first.startswith("# ci:") else ""


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    mkdocs = [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(out)]
    result = subprocess.run(mkdocs, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    return out


def _inventory(site) -> set[str]:
    data = (site / "objects.inv").read_bytes()
    start = 0
    for _ in range(4):  # four header lines, then the zlib-compressed inventory
        start = data.index(b"\n", start) + 1
    return {line.split()[0] for line in zlib.decompress(data[start:]).decode().splitlines()}


def test_the_site_builds_strict_with_an_entry_for_every_public_name(site):
    sys.path.insert(0, str(DOCS))
    try:
        from hooks import public_names
    finally:
        sys.path.pop(0)
    documented = _inventory(site)
    missing = [
        f"{tier}.{name}"
        for tier in TIERS
        for name in public_names(tier)
        if f"{tier}.{name}" not in documented
    ]
    assert not missing
    assert len(documented) > 300
    keys = (site / "scene-keys" / "index.html").read_text()
    for section in pf.scene.scene_sections():  # the generated schema page has every key
        for key in section.keys:
            assert f"<code>{key.name}</code>" in keys, (section.header, key.name)
    bad = (site / "bad-inputs" / "index.html").read_text()
    assert "did you mean" in bad.lower() and bad.count("<tr>") > 50


def test_every_run_file_dataset_is_on_the_run_file_page(tmp_path):
    import h5py

    setup = pf.Scene.from_toml((ROOT / "tests" / "held_plate.toml").read_text()).build()
    path = tmp_path / "held.h5"
    pf.solve(setup, output=str(path), n_steps=20)
    page = (DOCS / "run-files.md").read_text()
    names = []

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            names.append(name)

    with h5py.File(path, "r") as f:
        f.visititems(visit)
    generic = {_generic(name) for name in names}
    missing = [n for n in sorted(generic) if f"`/{n}`" not in page]
    assert not missing


def _generic(name: str) -> str:
    """A dataset's name with its field, frame and restart slot made placeholders."""
    name = re.sub(r"^restart/\d+/\w+$", "restart/<slot>/<field>", name)
    name = re.sub(r"^fields/\w+/(values|time)$", r"fields/<name>/\1", name)
    return re.sub(r"^frames/\w+/\d+$", "frames/<name>/<k>", name)


def _run(page, code, language, folder, cache_env):
    for name in ("examples", "calibration"):  # the scripts a page runs, as from a clone
        if not (folder / name).exists():
            (folder / name).symlink_to(ROOT / name)
    env = {**os.environ, **cache_env}
    env["PATH"] = f"{pathlib.Path(sys.executable).parent}:{os.environ['PATH']}"
    env.pop("JAX_ENABLE_X64", None)
    env["MPLBACKEND"] = "Agg"
    if language == "python":
        command = [sys.executable, "-c", code]
    elif language == "bash":
        command = ["bash", "-euo", "pipefail", "-c", code]
    elif language == "toml":
        check = "import sys, pdfrac_jax as pf; pf.Scene.from_toml(sys.stdin.read()).build()"
        command = [sys.executable, "-c", check]
    else:
        raise AssertionError(f"{page}: a ```{language} block; use python, bash or toml")
    result = subprocess.run(
        command,
        cwd=folder,
        env=env,
        input=code if language == "toml" else None,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert result.returncode == 0, f"{page}:\n{code}\n{result.stderr[-3000:]}"


# Pages whose blocks (the default ones too) run under `pytest -m slow` only: each compiles
# programs of its own for 15-60 s (seconds of the default run of 2026-12-22); the
# default suite runs the other pages, the command line's among them.
SLOW_PAGES = {
    "three-d.md": 60,
    "differentiating.md": 44,
    "sweeps.md": 43,
    "contact.md": 38,
    "figures.md": 18,
    "performance.md": 16,
}


def _page_params(kind: str):
    pages = {}
    for page, i, language, code in BLOCKS:
        if _kind(code) == kind:
            pages.setdefault(page, []).append((i, language, code))
    return sorted(pages.items())


def _default_pages():
    slow = pytest.mark.slow
    return [
        pytest.param(page, blocks, marks=slow) if page in SLOW_PAGES else (page, blocks)
        for page, blocks in _page_params("")
    ]


@pytest.mark.parametrize("page, blocks", _default_pages(), ids=lambda p: str(p)[:40])
def test_the_code_blocks_of_a_page_run(page, blocks, tmp_path, suite_cache_env):
    python = "\n\n".join(code for _, language, code in blocks if language == "python")
    for _, language, code in blocks:
        if language != "python":
            _run(page, code, language, tmp_path, suite_cache_env)
    if python:  # one session per page, after its shell blocks (which may make its files)
        _run(page, python, "python", tmp_path, suite_cache_env)


@pytest.mark.slow
@pytest.mark.parametrize("page, blocks", _page_params("slow"), ids=lambda p: str(p)[:40])
def test_the_long_code_blocks_of_a_page_run(page, blocks, tmp_path, suite_cache_env):
    for _, language, code in blocks:
        _run(page, code, language, tmp_path, suite_cache_env)


def test_every_block_is_run_somewhere():
    kinds = {_kind(code) for _, _, _, code in BLOCKS}
    assert kinds <= {"", "slow", "ci"}
    assert set(SLOW_PAGES) <= {page for page, _, _, _ in BLOCKS}  # no stale page name
    languages = {language for _, _, language, _ in BLOCKS}
    assert languages <= {"python", "bash", "toml"}, languages
    ci = [code for _, _, _, code in BLOCKS if _kind(code) == "ci"]
    readme = (ROOT / "README.md").read_text()
    for code in ci:  # what the pages say CI runs is what the README's first lines say
        for line in code.splitlines()[1:]:
            assert line.split("#")[0].strip() in readme
