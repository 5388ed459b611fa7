"""A tiny stand-in for OpenVLA's Hugging Face custom code, used by the OpenVLA tests and benchmarks.

It has OpenVLA's structure and interface, not its size: ``AutoProcessor`` / ``AutoModelFor...`` load it with
``trust_remote_code=True``; the processor turns (text, PIL image) into ``input_ids`` and ``pixel_values``; the
model projects 4x4 image patches (56x56 pixels each) into a 32-layer Llama 8 wide (``transformers.LlamaForCausalLM``:
as deep as OpenVLA's Llama-2-7B, so a forward pass costs about the same whatever the batch size, as on a GPU)
after <BOS>, as Prismatic does, and ``predict_action(input_ids=..., pixel_values=..., unnorm_key=..., do_sample=False)``
decodes 7 action tokens greedily with ``generate`` and unnormalises their bin centres with BOUNDS_Q99 from
``config.norm_stats[unnorm_key]``. Its weights are random (seeded), with an output head that only speaks action
tokens, so its actions are whatever the image makes them: tests compare them with the model called directly.
"""
