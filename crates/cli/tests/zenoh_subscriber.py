"""An independent Zenoh subscriber for the interoperability test: the Python eclipse-zenoh
package (not the Rust crate diversign uses) joins as a peer listening on the endpoint given,
subscribes to diversign/**, and prints one JSON line per sample on stdout:
{"key": ..., "encoding": ..., "payload": <the payload parsed as JSON, or null>, "text": <raw>}.
It prints "ready" once subscribed and exits when stdin closes or after the time limit."""
import json
import sys
import threading

import zenoh


def main():
    endpoint, limit_s = sys.argv[1], float(sys.argv[2])
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    lock = threading.Lock()

    def on_sample(sample):
        text = sample.payload.to_string()
        try:
            payload = json.loads(text)
        except ValueError:
            payload = None
        line = json.dumps({"key": str(sample.key_expr), "encoding": str(sample.encoding), "payload": payload, "text": text})
        with lock:
            sys.stdout.write(line + "\n")
            sys.stdout.flush()

    sub = session.declare_subscriber("diversign/**", on_sample)
    print("ready", flush=True)
    done = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.read(), done.set()), daemon=True).start()
    done.wait(limit_s)
    sub.undeclare()
    session.close()


if __name__ == "__main__":
    main()
