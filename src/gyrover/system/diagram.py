"""The process diagram of docs/system.md, as plain SVG (no plotting library).

    python -m gyrover.system.diagram docs/figures/system.svg
"""

from __future__ import annotations

import sys
from pathlib import Path

#: (name, x, y, what) of each box
BOXES = [
    ("sensor server", 40, 80, "robot behind Hardware; safety law"),
    ("controller", 520, 80, "modes; registered laws, same kernels"),
    ("communication server", 280, 250, "HTTP + WebSocket, 127.0.0.1, token"),
    ("recorder", 40, 420, "every topic -> MCAP; /tf; 100 ms chunks"),
    ("camera", 520, 420, "tripod camera: 25 Hz, 60 ms latency"),
    ("operator station", 280, 590, "console / scripts (issue 13)"),
]
#: (points, label, label position) of each arrow
ARROWS = [
    ([(280, 100), (520, 100)], "sensor/frame (1 kHz)", (330, 92)),
    ([(520, 128), (280, 128)], "actuator/command (1 kHz)", (320, 148)),
    ([(100, 144), (100, 390), (640, 390), (640, 420)],
     "sim/truth (lockstep; in real time the camera takes the telemetry)", (110, 384)),
    ([(160, 144), (290, 250)], "telemetry (50 Hz)", (108, 226)),
    ([(600, 420), (490, 314)], "camera/fix", (560, 360)),
    ([(330, 250), (220, 144)], "robot/camera", (282, 182)),
    ([(470, 250), (580, 144)], "supervisor/command, reply", (530, 210)),
    ([(400, 590), (400, 314)], "HTTP / WS: the only network socket", (410, 560)),
]
W, H = 240, 64


def svg() -> str:
    out = ['<svg xmlns="http://www.w3.org/2000/svg" width="800" height="680" '
           'font-family="sans-serif" font-size="13">',
           '<defs><marker id="a" markerWidth="10" markerHeight="8" refX="9" refY="4" '
           'orient="auto"><path d="M0,0 L10,4 L0,8 z" fill="#333"/></marker></defs>',
           '<rect x="20" y="30" width="760" height="500" fill="none" stroke="#999" '
           'stroke-dasharray="6 4"/>',
           '<text x="30" y="52" fill="#666">on board: separate OS processes (launcher-'
           'supervised), zenoh peers over unixsock-stream: no TCP, no UDP</text>',
           '<text x="30" y="518" fill="#a50">the recorder subscribes to every topic '
           '(gyrover/**)</text>']
    for pts, label, (lx, ly) in ARROWS:
        d = " ".join(f"{x},{y}" for x, y in pts)
        out.append(f'<polyline points="{d}" fill="none" stroke="#333" '
                   'marker-end="url(#a)"/>')
        out.append(f'<text x="{lx}" y="{ly}" fill="#05a">{label}</text>')
    for n, x, y, what in BOXES:
        out.append(f'<rect x="{x}" y="{y}" width="{W}" height="{H}" rx="8" fill="#f4f7fb" '
                   'stroke="#345"/>')
        out.append(f'<text x="{x + 10}" y="{y + 26}" font-weight="bold">{n}</text>')
        out.append(f'<text x="{x + 10}" y="{y + 47}" fill="#444" font-size="12">{what}</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


if __name__ == "__main__":  # pragma: no cover
    Path(sys.argv[1]).write_text(svg())
