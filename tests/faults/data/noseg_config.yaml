# configs/base.yaml restricted to the noseg pipeline, with a cheap matcher for 5-frame flights
# (SIFT on two pairs; superpoint weights may be absent).
ingest: {max_pair_dt_s: 1.0}
lidar: {cell_m: 0.10}
extrinsics: {method: sift, model: homography, ratio: 0.9, slope_deg: 5.0, n_pairs: 2, candidates: 3}
enhance: {method: percentile, polarity: cold, low_pct: 0.5, high_pct: 99.5}
align: {time_offset: pos, lidar_view: ortho}
