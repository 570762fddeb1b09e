#!/usr/bin/env python3
"""What a Rerun recording (.rrd) holds, read back with the Rerun SDK (rerun-sdk on PyPI).

Usage: rrd_counts.py FILE.rrd

Prints JSON: the number of recordings and blueprints in the file, and per entity path and
component the number of values logged at each `frame` (the frame timeline's value as a string)
and statically ("static"). A value count is the length of the component's list in that row:
the number of points of a Points2D, 1 for an image buffer.
"""

import json
import sys

import pyarrow.compute as pc
from rerun.experimental import RrdReader


def component_columns(batch):
    """The columns that hold components (neither a row id nor a timeline)."""
    timelines = {"frame", "time", "log_time", "log_tick"}
    return [
        name
        for name in batch.schema.names
        if name not in timelines and not name.startswith("rerun.controls.")
    ]


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    reader = RrdReader(sys.argv[1])
    entities = {}
    for chunk in reader.stream():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        frames = batch.column("frame").to_pylist() if "frame" in names else None
        entity = entities.setdefault(chunk.entity_path, {})
        for name in component_columns(batch):
            counts = entity.setdefault(name, {})
            # The outer list's lengths (a null row has none): no need to convert the values.
            lengths = pc.list_value_length(batch.column(name)).to_pylist()
            for row, length in enumerate(lengths):
                if length is None:
                    continue
                if chunk.is_static:
                    key = "static"
                elif frames is not None and frames[row] is not None:
                    key = str(frames[row])
                else:
                    continue
                counts[key] = counts.get(key, 0) + length
    print(
        json.dumps(
            {
                "recordings": len(reader.recordings()),
                "blueprints": len(reader.blueprints()),
                "entities": entities,
            },
            sort_keys=True,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
