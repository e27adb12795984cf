# vlaskills GPU pipeline: Grounding DINO finds the object by description, SAM cuts its
# mask, CLIP verifies its attributes. The weights are yours: export them to ONNX (see
# docs/gpu.md), put the files where the paths below say (or change the paths), and check
# each file before the first run:
#   vlaskills models check ~/vlaskills-models/groundingdino_swint_ogc.onnx --role grounding_dino_onnx
#   vlaskills find img.png --query "red mug" --config config/gpu.yaml
# Any key can be overridden: --set detector.grounding_dino_onnx.box_threshold=0.3
#
# Execution providers are tried in the order listed; one that this onnxruntime lacks
# (onnxruntime-gpu is needed for CUDA and TensorRT) is skipped with a log line, and CPU
# is always the last resort. TensorRT builds an engine per input shape on first use
# (minutes); trt_cache_dir keeps the engines across runs.
detector:
  backend: grounding_dino_onnx
  grounding_dino_onnx:
    model_path: ~/vlaskills-models/groundingdino_swint_ogc.onnx
    box_threshold: 0.35           # keep a query whose best token probability exceeds this
    text_threshold: 0.25          # its phrase: the tokens above this
    shorter_side: 800             # the original resize: shorter side 800 ...
    max_size: 1333                # ... longer side at most 1333
    runtime:
      # CUDA, not TensorRT: the caption length changes with every query, and TensorRT
      # would build a new engine for each new length
      providers: [CUDAExecutionProvider, CPUExecutionProvider]
      warmup_runs: 1
  yolo_onnx:                      # the closed-set alternative: --set detector.backend=yolo_onnx
    model_path: ~/vlaskills-models/yolov8n.onnx
    candidate_threshold: 0.1
    runtime:
      providers: [TensorrtExecutionProvider, CUDAExecutionProvider, CPUExecutionProvider]
      trt_cache_dir: ~/.cache/vlaskills/trt
segmenter:
  backend: sam_onnx
  sam_onnx:
    encoder_path: ~/vlaskills-models/sam_vit_b.encoder.onnx
    decoder_path: ~/vlaskills-models/sam_vit_b.decoder.onnx
    mask_threshold: 0.0           # on mask logits
    box_multimask: false          # boxes: SAM's single-mask output
    mask_source: low_res          # upscale low_res_masks here (right for every aspect ratio)
    runtime:
      providers: [TensorrtExecutionProvider, CUDAExecutionProvider, CPUExecutionProvider]
      trt_cache_dir: ~/.cache/vlaskills/trt
      trt_fp16: true
      warmup_runs: 1
  u2netp:
    threshold: 0.5
verifier:
  backend: clip_onnx
  clip_onnx:
    vision_path: ~/vlaskills-models/clip_vit_b32.vision_model.onnx
    text_path: ~/vlaskills-models/clip_vit_b32.text_model.onnx
    logit_scale: 100.0            # OpenAI CLIP's exp(logit_scale)
    crop_margin: 0.1
    runtime:
      providers: [CUDAExecutionProvider, CPUExecutionProvider]
      warmup_runs: 1
text_matcher:
  backend: minilm                 # used only with a closed-set detector (yolo_onnx)
detection:
  score_threshold: 0.35
  evidence_threshold: 0.15
  nms_iou: 0.45
  max_detections: 20
segmentation:
  min_mask_fraction: 0.05
  fallback: box
