"""The product's stage types, one module each (thin: orchestrate, validate, call libraries).

REGISTRY maps a stage type (as written in pipelines/*.yaml) to 'module:Class'; modules are
imported only when a pipeline uses them.
"""

REGISTRY: dict[str, str] = {
    "ingest": "levee_inspect.stages.ingest:Ingest",
    "lidar": "levee_inspect.stages.lidar:Lidar",
    "extrinsics": "levee_inspect.stages.extrinsics:Extrinsics",
    "polarity": "levee_inspect.stages.polarity:Polarity",
    "enhance": "levee_inspect.stages.enhance:Enhance",
    "align": "levee_inspect.stages.align:Align",
    "segment": "levee_inspect.stages.segment:Segment",
    "dilate": "levee_inspect.stages.dilate:Dilate",
    "rank": "levee_inspect.stages.rank:Rank",
    "locate": "levee_inspect.stages.locate:Locate",
    "ortho": "levee_inspect.stages.ortho:Ortho",
    "plume": "levee_inspect.stages.plume:Plume",
    "export": "levee_inspect.stages.export:Export",
}
