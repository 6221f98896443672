# The paper's multi-level screening (Su et al. 2024, Fig. 2): topology only, values in configs/.
name: multilevel
description: thermal cold regions (DNA-Net) screened by LiDAR water evidence, located and exported
stages:
  ingest:     {type: ingest,     inputs: {flight: $flight}}
  lidar:      {type: lidar,      inputs: {flight: "$flight:lidar,flight.yaml", frames: ingest}}
  polarity:   {type: polarity,   inputs: {frames: ingest, lidar: lidar}}
  extrinsics: {type: extrinsics, inputs: {frames: ingest, lidar: lidar}}
  enhance:    {type: enhance,    inputs: {frames: ingest, polarity: polarity}}
  segment:    {type: segment,    inputs: {enhanced: enhance}}
  align:      {type: align,      inputs: {frames: ingest, extrinsics: extrinsics, lidar: lidar}}
  dilate:     {type: dilate,     inputs: {masks: segment, aligned: align}}
  rank:       {type: rank,       inputs: {frames: ingest, enhanced: enhance, dilated: dilate, aligned: align,
                                          polarity: polarity}}
  locate:     {type: locate,     inputs: {ranked: rank, frames: ingest, dilated: dilate, aligned: align, lidar: lidar}}
  ortho:      {type: ortho,      inputs: {frames: ingest, enhanced: enhance, aligned: align, lidar: lidar}}
  plume:      {type: plume,      inputs: {frames: ingest, enhanced: enhance, lidar: lidar, ortho: ortho,
                                          polarity: polarity}}
  export:     {type: export,     inputs: {areas: locate, frames: ingest, enhanced: enhance, segmented: segment,
                                          dilated: dilate, aligned: align, lidar: lidar, ortho: ortho,
                                          polarity: polarity, plumes: plume}}
