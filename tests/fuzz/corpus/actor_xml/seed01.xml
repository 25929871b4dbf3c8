<variant file="quadraped/horse/base.xml" name="brown"><textures>
  <texture file="skeletal/horse_brown.png" name="baseTex"/><texture file="n.png" name="normTex"/></textures>
  <mesh>skeletal/m.dae</mesh></variant>