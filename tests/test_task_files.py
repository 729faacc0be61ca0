"""Task files: a user's own file runs; every corruption is one line naming the file and key."""

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import lrsel
from lrsel.domains import DOMAINS
from lrsel.errors import UserError
from lrsel.resources import models_dir, tasks_dir
from lrsel.spec import load_spec

PENDULUM = (tasks_dir() / "pendulum-swingup.toml").read_text()


def lrsel_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "lrsel.cli", *args], cwd=cwd, capture_output=True, text=True,
        env={**os.environ, "MUJOCO_GL": "disable"}, timeout=300,
    )  # fmt: skip


def edited(old: str, new: str) -> str:
    assert old in PENDULUM, old
    return PENDULUM.replace(old, new, 1)


CORRUPTIONS = {
    "missing key": (edited("discount = 0.97", ""), "discount: missing"),
    "missing table key": (edited('units = ["rad", "rad/s"]', ""), "state.units: missing"),
    "wrong type": (edited("discount = 0.97", 'discount = "high"'), "discount: expected a number"),
    "wrong list type": (edited("P = [1.0]", 'P = "one"'), "reward.P: expected a list"),
    "unknown top-level key": ("colour = 1\n" + PENDULUM, "colour: unknown key"),
    "unknown table key": (
        edited("[action]", "[action]\nvoltage = 3"),
        "action.voltage: unknown key",
    ),
    "NaN weight": (edited("Q = [5.0, 0.1]", "Q = [nan, 0.1]"), "reward.Q: expected finite"),
    "negative weight": (
        edited("P = [1.0]", "P = [-1.0]"),
        "reward.P: expected finite numbers >= 0",
    ),
    "inconsistent Q": (edited("Q = [5.0, 0.1]", "Q = [5.0]"), "reward.Q: expected 2 entries"),
    "inconsistent initial": (
        edited("initial = [[3.141592653589793, 0.0]]", "initial = [[3.14]]"),
        "state.initial: expected 2 entries",
    ),
    "inconsistent units": (
        edited('units = ["rad", "rad/s"]', 'units = ["rad"]'),
        "state.units: expected 2 entries",
    ),
    "unknown domain": (edited('domain = "pendulum"', 'domain = "cartpole"'), "domain: unknown"),
    "model of another domain": (
        edited('model = "pendulum.xml"', 'model = "arm.xml"'),
        "lacks the joint 'hinge'",
    ),
    "missing model": (edited('model = "pendulum.xml"', 'model = "nope.xml"'), "model: model file"),
    "unknown variant effect": (
        edited("effects = { delay = 1 }", "effects = { lag = 1 }"),
        "variants.delay: unknown effect",
    ),
    "bad variant value": (
        edited("effects = { delay = 1 }", "effects = { delay = -1 }"),
        "variants.delay: effect",
    ),
    "unknown agent table": (
        PENDULUM + "\n[agents.vgbp-fast]\nq = 1\n",
        "agents.vgbp-fast: unknown",
    ),
    "unknown agent key": (
        edited("solve_every = 1", "solve_every = 1\nsolve_often = 2"),
        "agents.vgbp-lstd.solve_often: agent vgbp-lstd has no such parameter",
    ),
    "bad agent value": (
        edited("q = 0.5", "q = -0.5"),
        "agents.vgbp-lstd.q: parameter q=-0.5: expected",
    ),
    "bad task scale": (
        edited("model_k = 30", "model_k = 2.5"),
        'agents."*".model_k: parameter model_k=2.5',
    ),
    "unknown task scale": (
        edited("model_k = 30", "model_k = 30\nmodel_z = 1"),
        'agents."*".model_z: no agent',
    ),
    "inconsistent task scale": (
        edited("rbf_count = [20, 20]", "rbf_count = [20, 20, 20]"),
        'agents."*".rbf_count: parameter rbf_count=[20, 20, 20]: expected 2 values',
    ),
    "not TOML": ("name = \n", "is not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(CORRUPTIONS))
def test_corrupted_task_files_are_one_clear_line(tmp_path, case):
    text, message = CORRUPTIONS[case]
    path = tmp_path / "mine.toml"
    path.write_text(text)
    shutil.copy(models_dir() / "pendulum.xml", tmp_path)
    with pytest.raises(UserError) as exc:
        load_spec(str(path))
    line = str(exc.value)
    assert "\n" not in line and "mine.toml" in line and message in line, line


def test_a_users_task_file_runs_with_its_model_beside_it(tmp_path):
    folder = tmp_path / "mine"
    folder.mkdir()
    text = edited('name = "pendulum-swingup"', 'name = "long-pendulum"')
    text = text.replace('model = "pendulum.xml"', 'model = "long.xml"')
    (folder / "task.toml").write_text(text)
    xml = (models_dir() / "pendulum.xml").read_text()
    (folder / "long.xml").write_text(xml)
    spec = load_spec(str(folder / "task.toml"))
    assert spec.name == "long-pendulum" and spec.model == (folder / "long.xml").resolve()
    env = lrsel.load(str(folder / "task.toml"))
    assert env.task.spec.name == "long-pendulum"

    out = lrsel_cli(
        "run", "mine/task.toml", "--agent", "vgbp-lstd", "--trials", "2", "--quiet",
        cwd=tmp_path,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    run_dir = Path(tmp_path, out.stdout.strip())
    assert (
        run_dir.name.startswith("long-pendulum_vgbp-lstd_") and (run_dir / "rep-000.csv").exists()
    )


def test_list_reports_a_broken_file_on_one_line_and_lists_the_rest(tmp_path):
    (tmp_path / "good.toml").write_text(edited('name = "pendulum-swingup"', 'name = "good"'))
    (tmp_path / "bad.toml").write_text(edited("discount = 0.97", ""))
    out = lrsel_cli("list", str(tmp_path), cwd=tmp_path)
    assert out.returncode == 2
    assert "good" in out.stdout and "bad.toml" not in out.stdout
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad.toml: discount: missing" in lines[0]


def test_run_of_a_broken_task_file_is_one_line_exit_2(tmp_path):
    (tmp_path / "bad.toml").write_text(edited("Q = [5.0, 0.1]", "Q = [5.0, -0.1]"))
    out = lrsel_cli("run", "bad.toml", "--agent", "zero", cwd=tmp_path)
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and "bad.toml: reward.Q" in out.stderr
    assert not (tmp_path / "runs").exists()


# -- the domains own their knowledge; the modules import without cycles ----------------------
def _modules() -> dict[str, Path]:
    root = Path(lrsel.__file__).parent
    out = {}
    for path in root.rglob("*.py"):
        rel = path.relative_to(root.parent).with_suffix("")
        name = ".".join(rel.parts).removesuffix(".__init__")
        out[name] = path
    return out


def test_no_module_outside_the_domains_names_their_elements_or_branches_on_them():
    names = {n for d in DOMAINS.values() for kind in d.required.values() for n in kind}
    names |= set(DOMAINS)
    offenders = []
    for module, path in _modules().items():
        if module.startswith("lrsel.domains"):
            continue
        tree = ast.parse(path.read_text())
        docstrings = {
            id(node.body[0].value)
            for node in ast.walk(tree)
            if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef))
            and node.body and isinstance(node.body[0], ast.Expr)
        }  # fmt: skip
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                if node.value in names and id(node) not in docstrings:
                    offenders.append(f"{module}:{node.lineno} {node.value!r}")
    assert not offenders, offenders


def import_graph() -> dict[str, set[str]]:
    """lrsel module → the lrsel modules it imports at module level."""
    modules = _modules()
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for module, path in modules.items():
        for node in ast.parse(path.read_text()).body:
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                subs = [f"{node.module}.{a.name}" for a in node.names]
                targets = [t for t in subs if t in modules] or [node.module]
            graph[module] |= {t for t in targets if t in modules and t != module}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the directed graph as a path [a, b, ..., a], or None (depth-first)."""
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> list[str] | None:
        state[m] = 1
        for t in sorted(graph.get(m, ())):
            if state.get(t) == 1:
                return path[path.index(t) :] + [t]
            if t not in state and (found := visit(t, path + [t])):
                return found
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m, [m])):
            return found
    return None


def test_the_cycle_finder_finds_cycles_and_only_cycles():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_module_level_imports_form_no_cycle():
    graph = import_graph()
    assert graph["lrsel.inspect.recording"] >= {"lrsel.inspect.sinks"}  # the graph is real
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


def test_retuning_agents_keeps_the_reference_fingerprint_and_physics_changes_it(tmp_path):
    from lrsel.reference.compute import fingerprint

    nominal = fingerprint("pendulum-swingup", "nominal")
    retuned = tmp_path / "retuned.toml"
    retuned.write_text(edited("q = 0.5", "q = 0.8").replace("model_k = 30", "model_k = 40"))
    assert fingerprint(str(retuned), "nominal") == nominal
    heavier = tmp_path / "heavier.toml"
    heavier.write_text(edited("Q = [5.0, 0.1]", "Q = [5.0, 0.2]"))
    assert fingerprint(str(heavier), "nominal") != nominal
