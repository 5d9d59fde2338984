"""Log-log line plots as plain SVG for the benchmark scripts (no plotting package needed)."""

import math


class Figure:
    """A white page with a title line, panels added with `log_panel`, written with `write`."""

    def __init__(self, width, height, title):
        self.height = height
        self.parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
                      'font-family="sans-serif">',
                      f'<rect width="{width}" height="{height}" fill="white"/>',
                      f'<text x="20" y="20" font-size="13">{title}</text>']

    def log_panel(self, box, x_label, y_unit, lines):
        """One panel at `box` (left, top, width, height) with log axes spanning every point of `lines`,
        each line (points [(x, y)], colour, dashed) drawn with its points marked."""
        parts = self.parts
        left, top, w, h = box
        xs = [x for points, _, _ in lines for x, _ in points]
        ys = [y for points, _, _ in lines for _, y in points]
        x_lo, x_hi = math.floor(math.log10(min(xs))), math.ceil(math.log10(max(xs)))
        y_lo, y_hi = math.floor(math.log10(min(ys))), math.ceil(math.log10(max(ys)))
        x_hi, y_hi = max(x_hi, x_lo + 1), max(y_hi, y_lo + 1)
        fx = lambda v: left + w * (math.log10(v) - x_lo) / (x_hi - x_lo)
        fy = lambda v: top + h - h * (math.log10(v) - y_lo) / (y_hi - y_lo)
        parts.append(f'<rect x="{left}" y="{top}" width="{w}" height="{h}" fill="none" stroke="#999"/>')
        parts.append(f'<text x="{left + w / 2}" y="{top + h + 32}" font-size="12" '
                     f'text-anchor="middle">{x_label}</text>')
        for e in range(x_lo, x_hi + 1):
            parts.append(f'<text x="{fx(10 ** e):.1f}" y="{top + h + 15}" font-size="11" '
                         f'text-anchor="middle">1e{e}</text>')
        for e in range(y_lo, y_hi + 1):
            parts.append(f'<text x="{left - 6}" y="{fy(10 ** e) + 4:.1f}" font-size="11" '
                         f'text-anchor="end">1e{e} {y_unit}</text>')
        for points, colour, dashed in lines:
            points = sorted(points)
            line = " ".join(f"{fx(x):.1f},{fy(y):.1f}" for x, y in points)
            dash = ' stroke-dasharray="4 3"' if dashed else ""
            parts.append(f'<polyline points="{line}" fill="none" stroke="{colour}" stroke-width="1.5"{dash}/>')
            for x, y in points:
                parts.append(f'<circle cx="{fx(x):.1f}" cy="{fy(y):.1f}" r="3" fill="{colour}"/>')

    def write(self, path, footer):
        """Closes the figure with a footer line and writes it to `path`."""
        self.parts.append(f'<text x="20" y="{self.height - 8}" font-size="11">{footer}</text>')
        self.parts.append("</svg>")
        path.write_text("\n".join(self.parts) + "\n")
