"""Hand synergies: a model of how fingers move together, fitted from recordings, that fills
in a finger the glove loses (offline across a gap, live after a loss).

=================  ==============================================================
``model``          :mod:`ocp_hand.synergy.model`: the Gaussian, its rule, its file
``fit``            :mod:`ocp_hand.synergy.fit`: fitting both from recordings
``evaluate``       :mod:`ocp_hand.synergy.evaluate`: gaps on recordings, scored
``repair``         :mod:`ocp_hand.synergy.repair`: the estimates, on key frames
=================  ==============================================================
"""
