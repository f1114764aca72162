"""The contract tables ``esk check`` prints (rich)."""

from __future__ import annotations

from rich.table import Table

from engine.compile.compiled import CompiledLoop


def _reads(skill) -> str:  # type: ignore[no-untyped-def]
    parts = [k if fresh else f"{k}~" for k, fresh in skill.reads]
    parts += [f"{k}?" for k in skill.optional]
    return ", ".join(parts)


def contract_tables(c: CompiledLoop) -> list[Table]:
    """Skills by phase, routes, and budgets."""
    skills = Table(title=f"loop '{c.spec.name}': skill contracts (reads: x fresh, x~ may be stale, x? optional)")
    for col in ("phase", "skill", "fn", "reads", "writes", "requires", "routes", "failures → route", "H max"):
        skills.add_column(col)
    for phase in c.order:
        ph = c.phases[phase]
        for i, name in enumerate(ph.skills):
            s = c.skills[name]
            failures = ", ".join(f"{code}→{f.route or '-'}{' (infra)' if f.infra else ''}" for code, f in s.spec.failures.items())
            skills.add_row(
                phase if i == 0 else "", name, s.spec.fn, _reads(s), ", ".join(sorted(s.writes)), ", ".join(ch.label for ch in s.requires),
                ", ".join(sorted(s.routes)), failures, str(s.max_horizon or ""),
            )
        exit_ = ", ".join(ch.label for ch in ph.exit) or "-"
        skills.add_row("", f"[dim]exit: {exit_}; next: {ph.next or 'routes only'}[/]", "", "", "", "", "", "", "", end_section=True)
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
    return [skills, routes, budgets]
