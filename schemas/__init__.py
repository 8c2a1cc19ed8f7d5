"""The navigation behaviour as JDE schemas (paper, section 3): Navigation (root, actuation)
wakes Build-Gradient (perceptive: the distance field), then Follow-Gradient and VFF
(actuation siblings, VFF first when both are READY). Algorithms come from :mod:`navigation`;
transport and activation from :mod:`jde_runtime`."""
