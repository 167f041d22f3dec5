"""Read a .rrd written by the bench with the official rerun-sdk and print, per entity path,
how many rows carry a scalar on the `sim_time` timeline (JSON on stdout).

rerun-sdk 0.36 reads recordings through a local catalog server on loopback."""
import json
import sys

import rerun as rr

path = sys.argv[1]
server = rr.server.Server(host="127.0.0.1", datasets={"runs": [path]})
try:
    # Keep every object alive until the table is materialised: the query runs across an
    # FFI boundary and fails if its context provider has been collected.
    client = server.client()
    dataset = client.get_dataset("runs")
    frame = dataset.reader(index="sim_time")
    table = frame.to_arrow_table()
finally:
    try:
        server.shutdown()
    except Exception:
        pass

counts = {}
widths = {}
for name in table.column_names:
    # Columns are named "<entity path>:<Archetype>:<component>".
    if not name.endswith(":Scalars:scalars"):
        continue
    entity = name.split(":")[0]
    col = table.column(name)
    counts[entity] = len(col) - col.null_count
    # Series per row: the length of the first non-null list.
    widths[entity] = next((len(v) for v in col.to_pylist() if v is not None), 0)
times = table.column("sim_time")
print(json.dumps({
    "version": rr.__version__,
    "rows": table.num_rows,
    "scalar_rows": counts,
    "series": widths,
    "columns": table.column_names,
    "sim_time_type": str(times.type),
}))
