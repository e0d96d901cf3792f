"""source stages: where a pipeline's scene comes from (a bundle on disk, or the synthetic world)."""
