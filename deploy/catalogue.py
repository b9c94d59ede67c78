#!/usr/bin/env python3
"""How long a catalogue of drafts takes on a cluster, from `clothbake plan --json`.

Reads the plan of some weave files on stdin and schedules a catalogue of --drafts drafts
drawn from them in turn (draft k is weave k mod W) on --nodes nodes of --slots tasks each:
every task takes its plan's estimate (seconds on the 2-core reference machine, so a slot is
2 cores), a weave's steps run in order (optics, then its light tasks, then its transport
tasks, then its merge, as deploy/slurm/submit.sh chains them), and a free slot takes the
ready task that was ready first. Prints the catalogue's work, its longest chain and the
simulated time to the last table.

    clothbake plan W1.toml W2.toml ... --shards 8 --json | deploy/catalogue.py --drafts 500 --nodes 64
"""

import argparse
import heapq
import json
import sys
from collections import deque


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drafts", type=int, default=500)
    ap.add_argument("--nodes", type=int, default=64)
    ap.add_argument("--slots", type=int, default=1, help="2-core tasks per node at once")
    a = ap.parse_args()
    plan = json.load(sys.stdin)
    weaves = [[[t["seconds"] for t in s["tasks"]] for s in w["steps"]] for w in plan["weaves"]]
    if not weaves:
        sys.exit("catalogue.py: the plan holds no weave")
    drafts = [weaves[k % len(weaves)] for k in range(a.drafts)]
    work = sum(sum(map(sum, d)) for d in drafts)
    chain = max(sum(map(max, d)) for d in drafts)

    # Tasks start in the order they became ready (a draft's next step is released when the
    # last task of its step ends), as soon as a slot is free.
    slots = a.nodes * a.slots
    ready = deque((k, 0, i) for k in range(len(drafts)) for i in range(len(drafts[k][0])))
    left = {(k, 0): len(drafts[k][0]) for k in range(len(drafts))}
    running = []  # (finish, draft, step)
    now, free = 0.0, slots
    while ready or running:
        while free and ready:
            k, step, i = ready.popleft()
            heapq.heappush(running, (now + drafts[k][step][i], k, step))
            free -= 1
        now, k, step = heapq.heappop(running)
        free += 1
        left[(k, step)] -= 1
        if left[(k, step)] == 0 and step + 1 < len(drafts[k]):
            nxt = drafts[k][step + 1]
            left[(k, step + 1)] = len(nxt)
            ready.extend((k, step + 1, i) for i in range(len(nxt)))
    end = now
    print(f"{a.drafts} drafts from {len(weaves)} weave files, {plan['shards']} shards each")
    print(f"work: {work / 3600:.1f} h of 2-core task time; longest chain of one draft: {chain / 60:.1f} min")
    print(f"on {a.nodes} nodes x {a.slots} slot(s): {end / 3600:.2f} h to the last table "
          f"(lower bound {max(work / slots, chain) / 3600:.2f} h)")


if __name__ == "__main__":
    main()
