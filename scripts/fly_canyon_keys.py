#!/usr/bin/env python3
"""Press the console's keyboard-hand keys for canyon_milling, reading only what the screen shows.

A stand-in for a person at the keyboard, not a person: it runs the console in tmux, reads the
panes with ``tmux capture-pane`` (the swarm panel's centroid, the influence panel's planes and
weights, the status line's time) twice a second, and answers with ``tmux send-keys``, as a
person would with the same screen and the same keys (docs/console.md, "Fly the canyon"):

* wait for the mill: the swarm panel's m_group at ``--mill`` or more for ``--mill-hold-s``
  (the shipped shepherd's rule), and not before ``--start-s``;
* **b** engages both hands; the left hand (its plane faces E) is held east of the swarm by
  the gap's offset (**a**/**d**, at most ``--lateral-m``), which pulls the swarm across to the
  gap's line; the right hand (its plane faces N) is held ``--ahead-m`` north of the swarm
  (**w**/**s**), which pulls it forward;
* past ``--hold-n-m`` north while the swarm is off the gap's line by more than
  ``--aligned-m``, the right plane comes back to the swarm (no pull toward the wall) until it
  is on the line; then forward again, through the gap;
* once the swarm is ``--done-n-m`` north, ctrl+q (the console replays the recording and writes
  ``RUN_DIR/metrics.json``).

    python scripts/fly_canyon_keys.py --seed 104 --speed-factor 2 --out runs/fly104

Every screen it read and every key it pressed go to ``OUT/keys_script.log``.
"""

from __future__ import annotations

import argparse
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

STEP_M = 0.5  # one key press moves a keyboard hand 0.5 m (step_m 0.05 x scale 10)
ROOT = Path(__file__).resolve().parents[1]

T_RE = re.compile(r"· t (-?\d+\.\d) s ·")
MILL_RE = re.compile(r"m_group (\d\.\d\d)")
CENTROID_RE = re.compile(r"centroid N (-?\d+\.\d) E (-?\d+\.\d)")
ACTIVE_RE = re.compile(r"active hand (left|right)")
HAND_RE = re.compile(r"\b(left|right) +(?:tracked|LOST) +(?:ENGAGED|free) +w (\d\.\d\d) normal (\S+) +plane (?:at the swarm|"
                     r"(\d+\.\d) m ([NSEW]) of the swarm)")
SIGN = {"N": 1.0, "E": 1.0, "S": -1.0, "W": -1.0}


def tmux(*args: str) -> str:
    return subprocess.run(["tmux", *args], check=True, capture_output=True, text=True).stdout


def read(session: str) -> tuple[str, dict]:
    screen = tmux("capture-pane", "-p", "-t", session)
    seen: dict = {}
    if m := T_RE.search(screen):
        seen["t"] = float(m.group(1))
    if m := CENTROID_RE.search(screen):
        seen["n"], seen["e"] = float(m.group(1)), float(m.group(2))
    if m := MILL_RE.search(screen):
        seen["m"] = float(m.group(1))
    if m := ACTIVE_RE.search(screen):
        seen["active"] = m.group(1)
    for m in HAND_RE.finditer(screen):
        off = 0.0 if m.group(4) is None else SIGN[m.group(5)] * float(m.group(4))
        seen[m.group(1)] = (float(m.group(2)), off)  # (weight, signed offset along N or E)
    return screen, seen


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--speed-factor", type=float, default=2.0)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--scenario", default="canyon_milling")
    ap.add_argument("--session", default="fly")
    ap.add_argument("--gap-east-m", type=float, default=20.0, help="the gap's centre line (the map shows it)")
    ap.add_argument("--start-s", type=float, default=15.0)
    ap.add_argument("--mill", type=float, default=0.6)
    ap.add_argument("--mill-hold-s", type=float, default=10.0)
    ap.add_argument("--ahead-m", type=float, default=8.0)
    ap.add_argument("--lateral-m", type=float, default=6.0)
    ap.add_argument("--aligned-m", type=float, default=3.0)
    ap.add_argument("--hold-n-m", type=float, default=22.0)
    ap.add_argument("--done-n-m", type=float, default=75.0)
    ap.add_argument("--max-presses", type=int, default=8, help="per look (a person holding a key)")
    ap.add_argument("--screens", type=float, nargs="*", default=[],
                    help="loop times (s) at which to save the screen to OUT/screen-T.txt")
    ap.add_argument("--look-s", type=float, default=0.5, help="wall seconds between looks")
    args = ap.parse_args()

    args.out.mkdir(parents=True, exist_ok=True)
    log = (args.out / "keys_script.log").open("w", encoding="utf-8")
    console = (f"{shlex.quote(str(ROOT / '.venv/bin/swarmgcs'))} console --backend kinematic --scenario {args.scenario} "
               f"--operator keyboard --seed {args.seed} --speed-factor {args.speed_factor:g} --out {shlex.quote(str(args.out))}")
    tmux("new-session", "-d", "-s", args.session, "-x", "200", "-y", "55", f"{console}; sleep 120")
    log.write(f"# {console}\n")

    def press(*keys: str) -> None:
        tmux("send-keys", "-t", args.session, *keys)
        log.write(f"  press {' '.join(keys)}\n")

    def hold(hand: str, seen: dict, want: float, plus: str, minus: str) -> None:
        off = seen[hand][1]
        n = round((want - off) / STEP_M)
        if abs(want - off) < 2 * STEP_M or n == 0:
            return
        if seen.get("active") != hand:
            press("v")
            seen["active"] = hand
        n = max(-args.max_presses, min(args.max_presses, n))
        press(*([plus] * n if n > 0 else [minus] * -n))

    engaged_at = None
    milling_since = None
    done_at = None
    deadline = time.monotonic() + 600.0
    try:
        while time.monotonic() < deadline:
            time.sleep(args.look_s)
            screen, seen = read(args.session)
            if "console: logs in" in screen:  # the console has quit and printed where its logs went
                break
            if not {"t", "m", "n", "e", "left", "right"} <= seen.keys():
                continue
            for at in [a for a in args.screens if seen["t"] >= a]:
                (args.out / f"screen-{at:g}.txt").write_text(screen, encoding="utf-8")
                args.screens.remove(at)
            log.write(f"t {seen['t']:.1f}  m_group {seen['m']:.2f}  centroid N {seen['n']:.1f} E {seen['e']:.1f}  active {seen.get('active')}  "
                      f"left w {seen['left'][0]:.2f} {seen['left'][1]:+.1f} m E  right w {seen['right'][0]:.2f} "
                      f"{seen['right'][1]:+.1f} m N\n")
            if done_at is not None:
                if time.monotonic() > done_at:
                    press("C-q")
                    done_at = float("inf")
                continue
            if engaged_at is None:
                if seen["m"] < args.mill:
                    milling_since = None
                elif milling_since is None:
                    milling_since = seen["t"]
                if seen["t"] < args.start_s or milling_since is None or seen["t"] - milling_since < args.mill_hold_s:
                    continue
                press("b")  # both hands engaged (fading in)
                engaged_at = seen["t"]
                continue
            off_line = args.gap_east_m - seen["e"]
            hold("left", seen, max(-args.lateral_m, min(args.lateral_m, off_line)), "d", "a")
            toward_wall = seen["n"] < args.hold_n_m or abs(off_line) < args.aligned_m or seen["n"] > 44.0
            hold("right", seen, args.ahead_m if toward_wall else 0.0, "w", "s")
            if seen["n"] > args.done_n_m:
                done_at = time.monotonic() + 2.0
            log.flush()
        else:
            print("fly_canyon_keys: no end within 600 s", file=sys.stderr)
            return 1
    finally:
        log.close()
        subprocess.run(["tmux", "kill-session", "-t", args.session], capture_output=True)
    print(f"fly_canyon_keys: flown; {args.out}/metrics.json, inputs.jsonl, operator.jsonl, keys_script.log")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
