"""The depth probe (ReVLA Fig. 3) on the benchmark's own scenes.

    render     RGB-D pairs of a seeded set of episodes of every suite (the simulator's environment)
    dataset    the rendered dataset on disk, read without the simulator
    targets    the policy's image pipeline (OpenVLA's resize) applied to the image and the depth; patch targets
    features   patch features of an encoder (a policy checkpoint's, a timm model, or a control), cached per sample
    ridge      the closed-form ridge probe, its ridge chosen by cross-validation over training episodes
    dpt        a small DPT-style head trained for a fixed number of steps with a fixed seed
    metrics    RMSE, AbsRel and delta < 1.25 per suite and region
    figure     the paper's figure: input, ground truth, prediction per encoder
    run        ``ood-bench probe depth``: features, fit, results (JSON, CSV, figure, page)
    page       the results as a static page, and the fragment a report page embeds
"""
