"""Game-play fine-tuning of the VISITRON navigator with frozen partners (:mod:`agents.finetune.train`)."""
