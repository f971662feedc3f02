"""An RCL parser learned from demonstrations alone: instructions, starts and the paths people took, no programs.

* :mod:`.actions`: the program pieces a reading is made of (RCL, with the landmark terms) and their symbols;
* :mod:`.execution`: what each piece does from each pose of a map, run once by the RCL interpreter;
* :mod:`.features`: the words of an instruction as features;
* :mod:`.search`: the best readings of a sentence from a pose: pieces aligned to spans of words;
* :mod:`.learner`: :class:`~.learner.DemonstrationParser`, the estimator (a latent-variable perceptron);
* :mod:`.evaluation`: the SAIL protocol (train on two maps, test on the third), paragraphs, calibration;
* :mod:`.commands`: ``groundling train sail``, ``groundling eval sail``, ``groundling sail follow``.
"""
