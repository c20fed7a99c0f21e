"""Strangers on Zenoh for `watch`'s bound on names (crates/cli/tests/zenoh.rs): the Python
eclipse-zenoh package joins as a peer listening on the endpoint given and, for each of N names,
declares the liveliness token diversign/NAME/alive and puts a recognition sample on
diversign/NAME/recognition every 0.2 s, until the file DROP exists; then it undeclares the tokens
(the vehicles are gone), prints "dropped" and exits after the time limit or when the file
DONE exists.

Usage: zenoh_strangers.py ENDPOINT N DROP DONE LIMIT_S"""
import json
import os
import sys
import time

import zenoh


def main():
    endpoint, n, drop, done, limit = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], float(sys.argv[5])
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    names = [f"stranger-{i}" for i in range(n)]
    tokens = [session.liveliness().declare_token(f"diversign/{m}/alive") for m in names]
    print("declared", flush=True)
    start, frame = time.time(), 0
    while not os.path.exists(drop) and time.time() - start < limit:
        for m in names:
            session.put(f"diversign/{m}/recognition", json.dumps({"t": frame * 0.2, "frame": frame, "label": "NONE"}))
        frame += 1
        time.sleep(0.2)
    # The last samples reach the watcher before the tokens go (else a refused name's late sample
    # could take a gone one's place: right, but not what the test counts).
    time.sleep(1.0)
    for t in tokens:
        t.undeclare()
    print("dropped", flush=True)
    while not os.path.exists(done) and time.time() - start < limit:
        time.sleep(0.05)
    session.close()


main()
