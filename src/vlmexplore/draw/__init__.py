"""Pictures of maps: the paper's annotated top-down map (Figure 3), used for prompts and map.png."""
