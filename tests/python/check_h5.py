"""List every dataset of a run file with its shape and `units` attribute (JSON on stdout).

Used by tests/viewers.rs: h5py, not the bench's own reader, must read the file."""
import json
import sys

import h5py

out = {}
with h5py.File(sys.argv[1], "r") as f:
    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            units = obj.attrs.get("units")
            if isinstance(units, bytes):
                units = units.decode()
            data = obj[()]
            out["/" + name] = {
                "shape": list(obj.shape),
                "units": units,
                "finite": bool(__import__("numpy").isfinite(data).all()) if data.dtype.kind == "f" else True,
            }
    f.visititems(visit)
    attrs = {k: (v.decode() if isinstance(v, bytes) else str(v)) for k, v in f.attrs.items()}
print(json.dumps({"datasets": out, "attrs": attrs}))
