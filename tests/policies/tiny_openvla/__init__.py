"""A few-parameter stand-in for OpenVLA's Hugging Face custom code, used by test_openvla_tiny.py.

It has OpenVLA's interface, not its network: ``AutoProcessor`` / ``AutoModelFor...`` load it with
``trust_remote_code=True``; the processor turns (text, PIL image) into ``input_ids`` and
``pixel_values``; ``predict_action(input_ids=..., pixel_values=..., unnorm_key=..., do_sample=False)``
returns a 7-D action unnormalised with BOUNDS_Q99 from ``config.norm_stats[unnorm_key]``.
"""
