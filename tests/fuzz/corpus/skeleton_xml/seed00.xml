<?xml version="1.0" encoding="utf-8"?>
<skeletons>
  <standard_skeleton title="T" id="Quad">
    <bone name="root"><bone name="spine"><bone name="head"/></bone><bone name="tail"/></bone>
  </standard_skeleton>
  <skeleton title="Export" target="Quad">
    <identity><root>Root</root></identity>
    <bone name="Root"><target>root</target>
      <bone name="Spine"><target>spine</target><bone name="Head"><target>head</target></bone></bone>
    </bone>
  </skeleton>
</skeletons>