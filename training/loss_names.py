"""The names of the training losses (training.losses), kept apart so the command line lists them without torch."""
LOSS_NAMES = ("vm-rel", "vm-abs", "cc-rel", "cc-abs")
