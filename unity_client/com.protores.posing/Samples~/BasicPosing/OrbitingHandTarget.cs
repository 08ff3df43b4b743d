#nullable enable
using ProtoRes.Posing.Retargeting;
using ProtoRes.Posing.Unity;
using UnityEngine;

namespace ProtoRes.Posing.Samples
{
    /// <summary>
    /// Play-mode demo: put this on an empty GameObject, point it at a character's
    /// <see cref="ProtoResPosingRig"/>, press Play. It pins the feet, pins one hand to this
    /// object, and moves this object in a small circle; the rig streams a request whenever the
    /// target moves and applies the newest answer after the Animator each frame.
    /// </summary>
    public sealed class OrbitingHandTarget : MonoBehaviour
    {
        [SerializeField]
        [Tooltip("The character to pose (a Humanoid with a ProtoResPosingRig).")]
        private ProtoResPosingRig? rig = null;

        [SerializeField]
        private HumanBodyBones bone = HumanBodyBones.RightHand;

        [SerializeField]
        [Tooltip("Circle radius, metres.")]
        private float radius = 0.15f;

        [SerializeField]
        private float turnsPerSecond = 0.25f;

        private Vector3 _center;

        private void Start()
        {
            if (rig == null)
            {
                Debug.LogWarning("OrbitingHandTarget: assign a ProtoResPosingRig", this);
                enabled = false;
                return;
            }
            // Start at the hand, so the first answer barely moves the body.
            var hand = rig.Binding.TransformOf(bone);
            if (hand != null)
                transform.position = hand.position;
            _center = transform.position;
            rig.PinFeet();
            var pin = rig.FindPin(bone, PinKind.Position) ?? rig.AddPinAtCurrentPose(bone, PinKind.Position);
            pin.target = transform;
            pin.enabled = true;
        }

        private void Update()
        {
            var angle = Time.time * turnsPerSecond * 2f * Mathf.PI;
            transform.position = _center + new Vector3(Mathf.Cos(angle) * radius, Mathf.Sin(angle) * radius, 0f);
        }
    }
}
