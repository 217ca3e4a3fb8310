"""Puts raw bytes on a key through a Zenoh session made from a client configuration
(TLS, credentials): what a client that skips armd's own tools could send. Waits up to
WAIT_S for a matching subscriber first (the bridge's, once its declaration reached this
session), and puts anyway after that; prints whether it matched.

usage: remote_put.py ENDPOINT CONFIG KEY HEX WAIT_S ENCODING
"""

import json
import sys
import time

import zenoh

endpoint, config, key = sys.argv[1], sys.argv[2], sys.argv[3]
payload, wait_s, encoding = bytes.fromhex(sys.argv[4]), float(sys.argv[5]), sys.argv[6]
conf = zenoh.Config.from_file(config)
conf.insert_json5("mode", '"client"')
conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
conf.insert_json5("scouting/multicast/enabled", "false")
session = zenoh.open(conf)
publisher = session.declare_publisher(key, encoding=zenoh.Encoding(encoding))
deadline = time.time() + wait_s
while not publisher.matching_status.matching and time.time() < deadline:
    time.sleep(0.01)
matched = publisher.matching_status.matching
publisher.put(payload)
# Closing flushes what is queued before the session ends.
session.close()
print("matched" if matched else "unmatched")
