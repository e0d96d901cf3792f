"""Export stages: user-visible files (videos, pictures, tables, BVH) from recovered poses.

Stages are pure and the engine owns I/O, with one deliberate exception: an export stage whose purpose is a
file a person opens (mp4, png, bvh, csv) takes an ``out_dir`` parameter and writes that file there. The
file's bytes are also kept in the artefact (a uint8 array), so the cache stays the source of truth and a
deleted file can be restored from it; ``out_dir: ""`` writes nothing. Because a cached stage does not
re-run, the file is (re)written only when the stage runs: use ``--force`` on the stage (or the artefact's
bytes) to restore a deleted file.
"""
