name: grasp_object
description: find the object (relaxing the threshold once), verify it, localize it, grasp it
root:
  sequence:
    name: grasp
    children:
      - selector:
          name: find, relaxing the threshold
          children:
            - find_object: {name: find}
            - find_object: {name: find relaxed, overrides: ["detection.score_threshold=0.15"]}
      - verify_object: {name: verify}
      - localize_pose: {name: localize}
      - propose_grasp: {name: grasp}
