"""The layers of rsfix/ import only downward (docs/architecture.md, "Layers")."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "rsfix"

# package -> rsfix packages it must not import
FORBIDDEN = {
    "ops": ("model", "methods", "pipeline", "video", "data", "training", "evaluation", "cli"),
    "model": ("methods", "pipeline", "video", "data", "training", "evaluation", "cli"),
    "video": ("methods", "pipeline", "model", "data", "training", "evaluation", "cli"),
    "methods": ("pipeline", "training", "evaluation", "cli", "data"),
    "pipeline": ("training", "evaluation", "cli", "data"),
    "data": ("methods", "pipeline", "training", "evaluation", "cli"),
    "evaluation": ("training", "cli", "pipeline"),
    "training": ("cli",),
}


def _imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append(node.module)
    return [m for m in out if m == "rsfix" or m.startswith("rsfix.")]


def _modules() -> list[tuple[str, Path]]:
    return [(p.relative_to(ROOT).parts[0] if len(p.relative_to(ROOT).parts) > 1 else "", p) for p in ROOT.rglob("*.py")]


def test_no_layer_imports_upward() -> None:
    bad = []
    for package, path in _modules():
        for module in _imports(path):
            parts = module.split(".")
            if len(parts) > 1 and parts[1] in FORBIDDEN.get(package, ()):
                bad.append(f"{path.relative_to(ROOT)} imports {module}")
    assert not bad, "\n".join(bad)


def test_only_the_cli_imports_the_cli() -> None:
    bad = [
        f"{p.relative_to(ROOT)}: {m}"
        for pkg, p in _modules()
        if pkg != "cli" and p.name != "__main__.py"
        for m in _imports(p)
        if m.startswith("rsfix.cli")
    ]
    assert not bad, "\n".join(bad)


def test_evaluation_uses_methods_through_the_registry_only() -> None:
    bad = [
        f"{p.relative_to(ROOT)}: {m}"
        for pkg, p in _modules()
        if pkg == "evaluation"
        for m in _imports(p)
        if m.startswith("rsfix.methods") and m not in ("rsfix.methods.registry", "rsfix.methods.base")
    ]
    assert not bad, "\n".join(bad)
