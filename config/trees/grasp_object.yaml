name: grasp_object
description: >-
  find the object (relaxing the threshold once), verify what the query says it is
  (colours; its noun by re-detection, so a relaxed find never ends on another object),
  localize it, grasp it
root:
  sequence:
    name: grasp
    children:
      - selector:
          name: find, relaxing the threshold
          children:
            - find_object: {name: find}
            - find_object: {name: find relaxed, overrides: ["detection.score_threshold=0.15"]}
      # verify, localize and grasp act on the target the find chose (the relaxed retry's
      # too): each runs its skill-table entry on the blackboard's target.
      # no description: the query's colours and noun ("the red mug on the left" → "red mug");
      # the selector and relation were resolved by the find
      - verify_object: {name: verify}
      - localize_pose: {name: localize}
      # outputs.grasp is the propose_grasp result: target, pose, grasp (+ base-frame twins)
      - propose_grasp: {name: grasp}
