"""SVG charts drawn by the server: the phase curves and the cross-play heat-map.

Plain SVG text, so the page needs no plotting library and nothing from the internet. Every name
that reaches a chart is escaped here (`_element`), as Jinja2 escapes the rest of the page; a
chart's hover text is an SVG `<title>`, which browsers show as a tooltip.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from markupsafe import Markup, escape

from ..config import LeagueConfig
from ..curves import PANELS, SERIES

WIDTH = 1000
PANEL_HEIGHT = 140
LEFT, RIGHT, TOP, GAP, BOTTOM = 52, 16, 44, 22, 40

# How each of `curves.SERIES` is drawn here, by its key: colour, and marker (None: a bare line).
SERIES_LOOK = {"training": ("#8a8f98", None), "scripted": ("#2e8b57", "circle"),
               "frozen": ("#7b4fa8", "square"), "gauntlet-mean": ("#e08214", "circle"),
               "gauntlet-worst": ("#b2182b", "square")}
LEGEND_COLUMNS, LEGEND_WIDTH = 3, 300
SIDE_COLOURS = {"defender": "#2166ac", "attacker": "#b2182b"}

# Heat-map colours: attacker wins (0) to defender wins (1), through a light neutral.
LOW, MIDDLE, HIGH = (178, 24, 43), (244, 241, 234), (33, 102, 172)
CELL_WIDTH, CELL_HEIGHT = 88, 42
LETTER_WIDTH = 7.4  # of the 12 px labels, about


def _element(tag: str, content: str = "", **attributes: object) -> str:
    """One SVG element; attribute names are written with '-' for '_' ('class_' is 'class')."""
    text = "".join(f' {name.rstrip("_").replace("_", "-")}="{escape(_number(value))}"'
                   for name, value in attributes.items())
    return f"<{tag}{text}>{content}</{tag}>"


def _number(value: object) -> object:
    return f"{value:.1f}" if isinstance(value, float) else value


def _svg(width: float, height: float, label: str, content: list[str]) -> Markup:
    return Markup(_element("svg", "".join(content), xmlns="http://www.w3.org/2000/svg",
                           viewBox=f"0 0 {width:.0f} {height:.0f}", width=round(width),
                           height=round(height), role="img", aria_label=label, class_="chart"))


def _tick_steps(total: int) -> list[int]:
    """About five round tick positions from 0 to `total` env steps."""
    if total <= 0:
        return [0]
    raw = total / 5
    magnitude = 10 ** (len(str(int(raw))) - 1)
    step = next(m * magnitude for m in (1, 2, 5, 10) if m * magnitude >= raw)
    return list(range(0, total + 1, step))


def _steps_label(steps: int) -> str:
    return f"{steps / 1000:g}k" if steps >= 1000 else str(steps)


def phase_curves(config: LeagueConfig, rows: dict[str, list[dict]]) -> Markup:
    """Defender success, collision rate and attacker success against league env steps, one
    panel each, every phase shaded by its learning side; points join only within a phase
    (its scripted opponent changes sides with the learner)."""
    total = config.steps_before(len(config.phases))
    plot_width = WIDTH - LEFT - RIGHT
    height = TOP + len(PANELS) * (PANEL_HEIGHT + GAP) - GAP + BOTTOM

    def x_of(steps: float) -> float:
        return LEFT + plot_width * steps / max(total, 1)

    content = []
    for index, (label, _, key) in enumerate(SERIES):
        column, row = index % LEGEND_COLUMNS, index // LEGEND_COLUMNS
        x, y = LEFT + LEGEND_WIDTH * column, 10 + 13 * row
        content.append(_element("text", escape(label), x=x + 24, y=y + 4, class_="legend")
                       + _element("line", x1=x, x2=x + 18, y1=y, y2=y,
                                  stroke=SERIES_LOOK[key][0], stroke_width=2))
    for panel, (title, value_of) in enumerate(PANELS):
        top = TOP + panel * (PANEL_HEIGHT + GAP)

        def y_of(value: float, top: float = top) -> float:
            return top + PANEL_HEIGHT * (1 - value)

        for index, phase in enumerate(config.phases):
            start, end = config.steps_before(index), config.steps_before(index + 1)
            content.append(_element("rect", x=x_of(start), y=top, width=x_of(end) - x_of(start),
                                    height=PANEL_HEIGHT, fill=SIDE_COLOURS[phase.side],
                                    fill_opacity=0.05 if phase.side == "defender" else 0.09))
            if panel == 0:
                content.append(_element("text", escape(f"{index}: {phase.side}"), x=x_of(start) + 4,
                                        y=top - 6, fill=SIDE_COLOURS[phase.side], class_="small"))
        for value in (0.0, 0.5, 1.0):
            content.append(_element("line", x1=LEFT, x2=WIDTH - RIGHT, y1=y_of(value),
                                    y2=y_of(value), class_="grid"))
            content.append(_element("text", f"{value:g}", x=LEFT - 6, y=y_of(value) + 4,
                                    text_anchor="end", class_="small"))
        content.append(_element("text", escape(title), x=LEFT + 6, y=top + 14, class_="panel-title"))
        for label, _, key in SERIES:
            content.extend(_series(config, rows.get(key, []), value_of, x_of, y_of, label,
                                   *SERIES_LOOK[key]))
    bottom = TOP + len(PANELS) * (PANEL_HEIGHT + GAP) - GAP
    for steps in _tick_steps(total):
        content.append(_element("text", _steps_label(steps), x=x_of(steps), y=bottom + 16,
                                text_anchor="middle", class_="small"))
    content.append(_element("text", "league env steps", x=LEFT + plot_width / 2, y=bottom + 34,
                            text_anchor="middle", class_="small"))
    return _svg(WIDTH, height, "phase curves", content)


def _series(config: LeagueConfig, rows: list[dict], value_of: Callable[[dict], float],
            x_of: Callable[[float], float], y_of: Callable[[float], float], label: str,
            colour: str, marker: str | None) -> list[str]:
    drawn = []
    for index in range(len(config.phases)):
        points = sorted((int(row["league_steps"]), value_of(row), row.get("member", ""))
                        for row in rows if int(row["phase"]) == index)
        if not points:
            continue
        path = " ".join(f"{x_of(steps):.1f},{y_of(value):.1f}" for steps, value, _ in points)
        drawn.append(_element("polyline", points=path, fill="none", stroke=colour,
                              stroke_width=1 if marker is None else 1.6))
        for steps, value, member in points if marker else ():
            hover = _element("title", escape(f"{member or label} at {steps:,} steps: {value:.3f}"))
            x, y = x_of(steps), y_of(value)
            shape = (_element("circle", hover, cx=x, cy=y, r=3.2, fill=colour)
                     if marker == "circle" else
                     _element("rect", hover, x=x - 3, y=y - 3, width=6, height=6,
                              fill=colour))
            drawn.append(shape)
    return drawn


def _blend(rate: float) -> str:
    low, high, share = (LOW, MIDDLE, rate * 2) if rate < 0.5 else (MIDDLE, HIGH, rate * 2 - 1)
    red, green, blue = (round(a + (b - a) * share) for a, b in zip(low, high))
    return f"#{red:02x}{green:02x}{blue:02x}"


def heatmap(defenders: Sequence[str], attackers: Sequence[str], cells: Sequence,
            link: Callable[[str, str], str]) -> Markup:
    """Defender success per (defender row, attacker column); `cells` are the API's CellPublic.
    A cell's hover text gives its outcome counts; a cell never played is left blank. Every
    cell, played or not, links to `link(defender, attacker)` (its episode's page)."""
    by_pair = {(cell.defender, cell.attacker): cell for cell in cells}
    left = 16 + LETTER_WIDTH * max(map(len, defenders), default=4)
    # Column labels run up and to the right at 35 degrees from the middle of their column.
    label = LETTER_WIDTH * max(map(len, attackers), default=4)
    top = 16 + 0.58 * label
    width = left + CELL_WIDTH * (len(attackers) - 0.5) + max(0.82 * label, CELL_WIDTH / 2) + 8
    height = top + CELL_HEIGHT * len(defenders) + 8
    content = []
    for column, attacker in enumerate(attackers):
        x = left + CELL_WIDTH * (column + 0.5)
        content.append(_element("text", escape(attacker), x=x, y=top - 8, class_="label",
                                transform=f"rotate(-35 {x:.1f} {top - 8:.1f})"))
    for row, defender in enumerate(defenders):
        y = top + CELL_HEIGHT * row
        content.append(_element("text", escape(defender), x=left - 8, y=y + CELL_HEIGHT / 2 + 4,
                                text_anchor="end", class_="label"))
        for column, attacker in enumerate(attackers):
            cell = by_pair.get((defender, attacker))
            x = left + CELL_WIDTH * column
            if cell is None:
                hover = f"{defender} vs {attacker}: not played yet"
                fill, text = "#ffffff", ""
            else:
                hover = (f"{defender} vs {attacker}: defender success {cell.success_rate:.1%} "
                         f"({cell.successes} of {cell.episodes} episodes, {cell.matches} rounds); "
                         f"capture {cell.capture}, timeout {cell.timeout}, breach {cell.breach}, "
                         f"collision {cell.collision}, passed {cell.passed}")
                fill, text = _blend(cell.success_rate), f"{cell.success_rate:.0%}"
            ink = "#ffffff" if cell is not None and abs(cell.success_rate - 0.5) > 0.3 else "#1d2430"
            content.append(_element("a", _element(
                "g", _element("title", escape(hover))
                + _element("rect", x=x, y=y, width=CELL_WIDTH - 2, height=CELL_HEIGHT - 2,
                           fill=fill, class_="cell")
                + _element("text", text, x=x + CELL_WIDTH / 2 - 1, y=y + CELL_HEIGHT / 2 + 4,
                           text_anchor="middle", fill=ink, class_="cell-value"),
                class_="matrix-cell", data_defender=defender, data_attacker=attacker),
                href=link(defender, attacker)))
    return _svg(width, height, "cross-play heat-map", content)
