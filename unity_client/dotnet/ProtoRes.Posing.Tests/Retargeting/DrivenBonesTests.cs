// Which rig bones a pose writes (Retargeter.DrivenBones): the only ones the editor records for Undo.
using System.Linq;
using ProtoRes.Posing.Retargeting;
using ProtoRes.Posing.Tests.Support;
using Xunit;

namespace ProtoRes.Posing.Tests.Retargeting
{
    public class DrivenBonesTests
    {
        [Fact]
        public void TheDrivenBonesAreTheMappedOnesAndTheHipsNoMore()
        {
            var skeleton = CmuSkeleton.Create();
            var rig = SyntheticRigs.FromServerSkeleton(skeleton, JointMap.CmuDefault, new SyntheticRigOptions { ExtraBones = true });
            var retargeter = new Retargeter(skeleton, rig, JointMap.CmuDefault);
            var driven = retargeter.DrivenBones;
            Assert.Equal(rig.BoneCount, driven.Count);
            for (var b = 0; b < rig.BoneCount; b++)
                Assert.Equal(retargeter.JointOfBone(b) >= 0 || b == retargeter.HipsBoneIndex, driven[b]);
            Assert.True(driven[rig.IndexOf("Hips")]);
            Assert.True(driven[rig.IndexOf("RightHand")]);
            Assert.True(retargeter.DrivenBoneIndices.Count < rig.BoneCount, "every bone driven: recording would not shrink");
            Assert.Equal(Enumerable.Range(0, rig.BoneCount).Where(b => driven[b]), retargeter.DrivenBoneIndices);
        }
    }
}
