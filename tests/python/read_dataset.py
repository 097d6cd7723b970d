"""Reads a dataset built by underfoot with pyarrow, pandas and numpy alone.

usage: read_dataset.py DATASET PARQUET_EXPORT NPZ_EXPORT TEST_SUBJECTS
Checks shapes, units in the metadata, hive partitions, splits.json against the
tables, the Parquet export and its dataset card, and the npz export; prints
rows, takes, subjects and the position unit.
"""
import sys, json
import pyarrow.dataset as ds, pyarrow.parquet as pq, pandas as pd
root = sys.argv[1]
table = ds.dataset(root + "/data", format="parquet", partitioning="hive").to_table()
assert table.schema.field("position").type.list_size == 69
assert table.schema.field("orientation").type.list_size == 92
assert table.schema.field("vgrf_left").type.list_size == 16
assert sorted(set(table.column("subject").to_pylist())) == ["S1", "S2"]
takes = pq.read_table(root + "/takes.parquet").to_pandas()
assert set(takes["split"]) <= {"train", "test"}
assert takes["frames"].sum() == table.num_rows
meta = json.loads(pq.read_metadata(root + "/" + takes["path"][0]).metadata[b"underfoot"])
units = dict(meta["units"])
assert units["vgrf_left"].startswith("body-weight"), units
subjects = pd.read_parquet(root + "/subjects.parquet")
# splits.json: the chosen test subjects, mirrored in the tables; validation
# windows only from training takes, inside them, not overlapping.
splits = json.load(open(root + "/splits.json"))
assert splits["test_subjects"] == sys.argv[4].split(","), splits["test_subjects"]
assert set(subjects[subjects["split"] == "test"]["id"]) == set(splits["test_subjects"])
assert set(takes[takes["split"] == "test"]["subject"]) == set(splits["test_subjects"])
val = pd.read_parquet(root + "/validation.parquet")
assert len(val) == len(splits["validation"]) > 0
assert not set(val["subject"]) & set(splits["test_subjects"])
frames = {(r.subject, r.take): r.frames for r in takes.itertuples()}
assert all(r.start_frame + r.frames <= frames[(r.subject, r.take)] for r in val.itertuples())
assert splits["validation_frames"] >= 0.1 * splits["train_frames"]
windows = pd.read_parquet(sys.argv[2] + "/data")
assert len(windows) > 0 and len(windows["position"][0]) == 240 * 69
assert "configs:" in open(sys.argv[2] + "/README.md").read()
import numpy as np
z = np.load(sys.argv[3] + "/train.npz")
assert z["position"].shape[1:] == (240, 69) and z["position"].dtype == np.float32
assert z["contact"].dtype == np.bool_ and z["contact"].shape[0] == len(windows)
assert str(z["subject"][0]).startswith("S")
assert np.allclose(z["vgrf"][0], np.stack(windows["vgrf"][0]).reshape(240, 32))
print(table.num_rows, len(takes), len(subjects), units["position"])
