# A structured skill failure (vlaskills SkillFailure); code is empty on success.
string code                       # NOT_FOUND, AMBIGUOUS, LOW_CONFIDENCE, ..., STALE_INPUT, CANCELLED
string message                    # one line a person understands
Candidate[] candidates            # what was seen, from the evidence
string[] hints                    # next actions a planner can take
string evidence_json              # the whole evidence object, as JSON
