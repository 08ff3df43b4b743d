using System;
using System.Linq;
using System.Numerics;
using ProtoRes.Posing.Retargeting;
using ProtoRes.Posing.Tests.Support;
using Xunit;

namespace ProtoRes.Posing.Tests.Retargeting
{
    /// <summary>The default CMU → Humanoid map, overrides, and validation messages.</summary>
    public class JointMapTests
    {
        private static HumanoidRig DefaultRig() =>
            SyntheticRigs.FromServerSkeleton(CmuSkeleton.Create(), JointMap.CmuDefault, new SyntheticRigOptions { ExtraBones = true });

        [Fact]
        public void TheDefaultMapsEveryCmuJoint()
        {
            var map = JointMap.CmuDefault;
            Assert.Equal(17, map.Bones.Count);
            Assert.Equal(2, map.Points.Count);
            Assert.Equal("Hips", map.Bones["hip"]);
            Assert.Equal("Spine", map.Bones["abdomen"]);
            Assert.Equal("Chest", map.Bones["chest"]);
            Assert.Equal("Neck", map.Bones["neck"]);
            Assert.Equal("Head", map.Bones["head"]);
            Assert.Equal("LeftUpperArm", map.Bones["lShldr"]);
            Assert.Equal("RightLowerArm", map.Bones["rForeArm"]);
            Assert.Equal("LeftHand", map.Bones["lHand"]);
            Assert.Equal("RightUpperLeg", map.Bones["rThigh"]);
            Assert.Equal("LeftLowerLeg", map.Bones["lShin"]);
            Assert.Equal("RightFoot", map.Bones["rFoot"]);
            Assert.Equal("LeftToes", map.Points["lToe"]);
            Assert.Equal("RightToes", map.Points["rToe"]);
            var skeleton = CmuSkeleton.Create();
            Assert.True(skeleton.JointNames.All(j => map.Bones.ContainsKey(j) || map.Points.ContainsKey(j)));
            map.Validate(skeleton, DefaultRig());
        }

        [Fact]
        public void EachCallGivesAnIndependentCopy()
        {
            var edited = JointMap.CmuDefault;
            edited.Remove("chest");
            Assert.True(JointMap.CmuDefault.Bones.ContainsKey("chest"));
        }

        [Fact]
        public void EntriesCanBeOverriddenAddedAndRemoved()
        {
            var map = JointMap.CmuDefault;
            map.Map("chest", "UpperChest");   // retarget the chest onto UpperChest instead
            Assert.Equal("UpperChest", map.Bones["chest"]);
            map.Map("lToe", "LeftToes");      // a point becomes a bone entry
            Assert.False(map.Points.ContainsKey("lToe"));
            Assert.Equal("LeftToes", map.Bones["lToe"]);
            Assert.True(map.Remove("lToe"));
            Assert.False(map.Remove("lToe"));
            map.MapPoint("lToe", "LeftToes");
            Assert.Equal("LeftToes", map.Points["lToe"]);
            var rig = DefaultRig();
            map.Validate(CmuSkeleton.Create(), rig);
            var retargeter = new Retargeter(CmuSkeleton.Create(), rig, map);
            Assert.Equal(-1, retargeter.JointOfBone(rig.IndexOf("Chest")));
            Assert.Equal(CmuSkeleton.Create().IndexOf("chest"), retargeter.JointOfBone(rig.IndexOf("UpperChest")));
        }

        [Fact]
        public void ValidationListsEveryProblemByName()
        {
            var map = JointMap.CmuDefault;
            map.Map("tail", "Tail");
            map.Map("lHand", "LeftFingers");
            map.Map("rHand", "LeftFoot");
            map.Remove("hip");
            var error = Assert.Throws<ArgumentException>(() => map.Validate(CmuSkeleton.Create(), DefaultRig()));
            Assert.Contains("joint 'tail' is not in the server's skeleton", error.Message);
            Assert.Contains("bone 'LeftFingers', which the rig does not have", error.Message);
            Assert.Contains("Remove(\"lHand\")", error.Message);
            Assert.Contains("bone 'LeftFoot' is the target of both 'lFoot' and 'rHand'", error.Message);
            Assert.Contains("root joint 'hip' must be mapped", error.Message);
            // The retargeter validates on construction with the same message.
            Assert.Equal(error.Message, Assert.Throws<ArgumentException>(() => new Retargeter(CmuSkeleton.Create(), DefaultRig(), map)).Message);
        }

        [Fact]
        public void AMappedBoneAboveTheHipsIsRefused()
        {
            var map = JointMap.CmuDefault;
            map.Map("chest", "Armature");
            var error = Assert.Throws<ArgumentException>(() => map.Validate(CmuSkeleton.Create(), DefaultRig()));
            Assert.Contains("bone 'Armature' (joint 'chest') is above the root's bone 'Hips'", error.Message);
        }

        [Fact]
        public void ToePointsAreIgnoredWhenTheRigHasNoToes()
        {
            // A rig without toe bones (they are optional in a Humanoid avatar).
            var full = DefaultRig();
            var bones = full.Bones.Where(b => b.Name != "LeftToes" && b.Name != "RightToes").ToList();
            Assert.Equal(full.BoneCount - 2, bones.Count);
            var rig = new HumanoidRig(bones.Select(b => new HumanoidBone(b.Name, Reindex(full, bones, b.ParentIndex), b.RestLocalPosition, b.RestLocalRotation)).ToList());
            var retargeter = new Retargeter(CmuSkeleton.Create(), rig, JointMap.CmuDefault);
            Assert.Equal(CmuSkeleton.Create().IndexOf("lFoot"), retargeter.PinJointOfBone(rig.IndexOf("LeftFoot")));
            Assert.Contains("no bone 'LeftToes'", Assert.Throws<ArgumentException>(() => retargeter.ToServer(PosingPin.ForPosition("LeftToes", Vector3.Zero))).Message);
        }

        [Fact]
        public void TheScaleNeedsBothFeet()
        {
            var map = JointMap.CmuDefault;
            map.Remove("lFoot");
            var error = Assert.Throws<ArgumentException>(() => new Retargeter(CmuSkeleton.Create(), DefaultRig(), map));
            Assert.Contains("\"LeftFoot\" and \"RightFoot\"", error.Message);
        }

        private static int Reindex(HumanoidRig full, System.Collections.Generic.List<HumanoidBone> kept, int parent) =>
            parent < 0 ? -1 : kept.FindIndex(b => b.Name == full.Bones[parent].Name);
    }
}
