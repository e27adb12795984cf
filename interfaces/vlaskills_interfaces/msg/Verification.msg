# A contrastive verification of a description.
string description
bool passed
float64 probability               # of the description, in [0, 1]
float64 margin                    # the description's probability minus the best alternative's
string[] prompts                  # the description and its alternatives, best first
float64[] scores                  # probabilities, parallel to prompts
string verifier                   # the backend that scored them
