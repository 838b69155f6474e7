"""A minimal Zenoh client for `animatron serve --zenoh` (the keys: docs/ros2.md, docs/live.md).

It joins the figure's Zenoh session, waits for a status message, sets the
expression joy 0.8, prints a few status lines for 2 s and, with --stream,
streams 1 s of binary FAP frames at 100 Hz (the jaw: open_jaw is FAP 3).

    pip install eclipse-zenoh==1.10.2
    animatron serve --rig config/rigs/reference-head.toml --bus sim --zenoh   # another shell
    python3 examples/zenoh_client.py [--connect tcp/127.0.0.1:7447] [--figure reference-head] [--stream]

Exit status: 0 done; 2 no status within 5 s (no server, or another --figure).
"""
import argparse, json, math, queue, struct, sys, time
import zenoh  # pip install eclipse-zenoh==1.10.2

p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
p.add_argument("--connect", default="tcp/127.0.0.1:7447", help="the server's Zenoh endpoint")
p.add_argument("--figure", default="reference-head", help="the key prefix R (serve's --zenoh-name)")
p.add_argument("--stream", action="store_true", help="also stream 1 s of FAP frames at 100 Hz")
args = p.parse_args()
key = f"animatron/{args.figure}"
conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
# No listener (nothing dials a client) and no multicast scouting (off on the server too): this
# client only dials the one endpoint it is given, so it opens no port and says nothing to the LAN.
conf.insert_json5("listen/endpoints", "[]")
conf.insert_json5("scouting/multicast/enabled", "false")
session = zenoh.open(conf)
# The callback runs on a Zenoh thread; a queue hands the samples to this one.
statuses = queue.Queue()
sub = session.declare_subscriber(f"{key}/status", lambda s: statuses.put(s.payload.to_bytes()))
try:
    # Wait for a first status before sending: it proves the server is there, and by then
    # the server's subscriber on cmd is known here, so the put below is not lost.
    try:
        statuses.get(timeout=5)
    except queue.Empty:
        print(f"no status on {key}/status within 5 s via {args.connect}; start the server:\n"
              "  animatron serve --rig config/rigs/reference-head.toml --bus sim --zenoh",
              file=sys.stderr)
        sys.exit(2)

    # A command is the WebSocket API's JSON as text. put is fire-and-forget; a get on the same
    # key (payload = the JSON) would return {"type":"ok"} or {"type":"error",...} instead.
    session.put(f"{key}/cmd", json.dumps({"type": "emotion", "word": "joy", "intensity": 0.8}))

    end, printed, st = time.monotonic() + 2.0, 0.0, {}
    while time.monotonic() < end:
        try:
            st = json.loads(statuses.get(timeout=0.5))
        except queue.Empty:
            continue
        if time.monotonic() - printed < 0.5:  # 10 Hz is too many lines to read: 2 a second
            continue
        printed = time.monotonic()
        ch = {c["name"]: c for c in st.get("channels", [])}
        shown = [n for n in ("corner_raise_l", "corner_raise_r", "jaw") if n in ch] or list(ch)[:3]
        targets = "  ".join(f"{n}={ch[n]['target']:.2f}{ch[n].get('unit', '')}" for n in shown)
        print(f"t={st.get('t', 0):.2f} state={st.get('state')}  {targets}")

    if args.stream:
        # Frame layout, little-endian: magic "AF", version 1, flags 0, sequence u32, n u16,
        # then n x (FAP number u16, value f32 in FAPU). The sequence goes up by one a frame so
        # the server can count lost frames; a frame breaking any rule is refused whole.
        t0 = time.monotonic()
        for seq in range(100):
            jaw = 400.0 * math.sin(math.pi * seq / 99)  # open and close the jaw once
            frame = struct.pack("<2sBBIH", b"AF", 1, 0, seq, 1) + struct.pack("<Hf", 3, jaw)
            session.put(f"{key}/faps", frame)
            # Sleep to an absolute deadline so the rate stays 100 Hz whatever put costs.
            time.sleep(max(0.0, t0 + (seq + 1) / 100 - time.monotonic()))
        time.sleep(0.3)  # let a status after the stream arrive, to show its frame counts
        while not statuses.empty():
            st = json.loads(statuses.get())
        print("streamed 100 frames; server's zenoh counts:", json.dumps(st.get("zenoh")))
finally:
    sub.undeclare()
    session.close()
