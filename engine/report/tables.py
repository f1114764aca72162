"""The contract tables ``esk check`` prints (rich)."""

from __future__ import annotations

from rich.table import Table

from engine.compile.compiled import CompiledLoop


def _reads(skill) -> str:  # type: ignore[no-untyped-def]
    parts = [k if fresh else f"{k}~" for k, fresh in skill.reads]
    parts += [f"{k}?" for k in skill.optional]
    return ", ".join(parts)


#: Below this console width the skill contracts are listed skill by skill (two columns) instead of one wide table.
WIDE = 160


def contract_tables(c: CompiledLoop, width: int = WIDE) -> list[Table]:
    """Skills by phase, routes, and budgets; every name is shown in full at any width (long lists fold)."""
    tables = [_skills_wide(c) if width >= WIDE else _skills_narrow(c), *_routes_and_budgets(c)]
    for table in tables:
        for column in table.columns:
            column.overflow = "fold"
    return tables


def _failures(s) -> str:  # type: ignore[no-untyped-def]
    return ", ".join(f"{code}→{f.route or '-'}{' (infra)' if f.infra else ''}" for code, f in s.spec.failures.items())


def _skills_narrow(c: CompiledLoop) -> Table:
    """One block per skill: field and value, so an 80-column terminal shows every name whole."""
    table = Table(title=f"loop '{c.spec.name}': skill contracts (reads: x fresh, x~ may be stale, x? optional)", show_header=False)
    table.add_column("field", style="dim", no_wrap=True)
    table.add_column("value")
    for phase in c.order:
        ph = c.phases[phase]
        exit_ = ", ".join(ch.label for ch in ph.exit) or "-"
        table.add_row(f"[bold]{phase}[/]", f"exit: {exit_}; next: {ph.next or 'routes only'}", end_section=True)
        for name in ph.skills:
            s = c.skills[name]
            fields = {
                "reads": _reads(s),
                "writes": ", ".join(sorted(s.writes)),
                "requires": ", ".join(ch.label for ch in s.requires),
                "routes": ", ".join(sorted(s.routes)),
                "failures": _failures(s),
                "H max": str(s.max_horizon or ""),
            }
            table.add_row(f"  [bold]{name}[/]", f"fn {s.spec.fn}")
            for i, (key, value) in enumerate((k, v) for k, v in fields.items() if v):
                table.add_row(f"    {key}", value, end_section=False)
        table.rows[-1].end_section = True
    return table


def _skills_wide(c: CompiledLoop) -> Table:
    skills = Table(title=f"loop '{c.spec.name}': skill contracts (reads: x fresh, x~ may be stale, x? optional)")
    for col in ("phase", "skill", "fn", "reads", "writes", "requires", "routes", "failures → route", "H max"):
        skills.add_column(col)
    for phase in c.order:
        ph = c.phases[phase]
        for i, name in enumerate(ph.skills):
            s = c.skills[name]
            failures = _failures(s)
            skills.add_row(
                phase if i == 0 else "",
                name,
                s.spec.fn,
                _reads(s),
                ", ".join(sorted(s.writes)),
                ", ".join(ch.label for ch in s.requires),
                ", ".join(sorted(s.routes)),
                failures,
                str(s.max_horizon or ""),
            )
        exit_ = ", ".join(ch.label for ch in ph.exit) or "-"
        skills.add_row("", f"[dim]exit: {exit_}; next: {ph.next or 'routes only'}[/]", "", "", "", "", "", "", "", end_section=True)
    return skills


def _routes_and_budgets(c: CompiledLoop) -> list[Table]:
    routes = Table(title="routes")
    for col in ("route", "to", "effect", "budget", "when exhausted"):
        routes.add_column(col)
    for name, r in c.routes.items():
        routes.add_row(name, r.to, r.effect or "", f"{r.budget} ({c.budgets[r.budget]})" if r.budget else "", r.on_exhausted or "")
    budgets = Table(title="budgets and invalidation")
    budgets.add_column("budget / artifact")
    budgets.add_column("value / made stale by a new version")
    for name, value in c.budgets.items():
        budgets.add_row(name, str(value))
    for kind, dependents in c.dag.dependents.items():
        budgets.add_row(f"{kind}{' (volatile)' if kind in c.dag.volatile else ''}", ", ".join(dependents) or "-")
    return [routes, budgets]
